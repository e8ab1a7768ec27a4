"""road_env: a car driving over ISO 8608 random roads, as physics and as Gymnasium environments.

Importing the package registers the environment ids ``road_env/FullCar-v0``, ``road_env/HalfCar-v0``,
``road_env/QuarterCar-v0`` and ``road_env/QuarterToFullCar-v0``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from road_env.envs.registration import register_envs as _register_envs

_register_envs()
