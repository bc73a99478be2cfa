"""ltlrl.irl"""
