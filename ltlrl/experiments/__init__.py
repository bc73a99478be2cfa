"""ltlrl.experiments"""
