"""ltlrl.product"""
