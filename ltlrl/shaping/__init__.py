"""ltlrl.shaping"""
