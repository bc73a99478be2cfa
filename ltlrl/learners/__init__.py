"""ltlrl.learners"""
