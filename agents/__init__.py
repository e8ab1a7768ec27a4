"""agents: classical semi-active controllers, the downstream task, SB3 training and evaluation.

>>> from agents.controllers import make_controller
>>> make_controller("skyhook").c_sky > 0
True
"""
