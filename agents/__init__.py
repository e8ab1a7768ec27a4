"""agents: suspension control tasks over road_env, one folder per task (:mod:`agents.tasks`), their classical
controllers and tables, and generic SB3 / RLlib training (:mod:`agents.train`, :mod:`agents.rllib`).

>>> from agents.tasks.semi_active.controllers import make_controller
>>> make_controller("skyhook").c_sky > 0
True
"""
