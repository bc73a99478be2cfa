"""ltlrl: LTL tasks, product MDPs, shaped actor-critic and behaviour-clustering IRL.

Stages (data flows one way): ``ltl`` -> ``product`` -> ``shaping`` -> ``learners`` / ``irl``.
"""

__version__ = "0.1.0"
