"""ltlrl.envs"""
