"""ltlrl.ltl"""
