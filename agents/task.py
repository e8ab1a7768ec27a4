"""The downstream task: semi-active 7-DOF suspension with realistic sensors, with or without road information.

Every agent and controller sees the same base observation of the env ``sensors`` :data:`SENSORS` —
heave / roll / pitch acceleration (IMU), body vertical velocity at each corner (integrated corner
accelerometers) and suspension velocity at each corner (differentiated travel sensors) — scaled by fixed
factors (:data:`SCALES`). The road variants append (through :mod:`estimators.wrappers`):

* ``"none"``: nothing;
* ``"estimated"``: :class:`~estimators.wrappers.RoadEstimateObservation` with the shipped default estimator
  for the accelerations (front-left road, lag 0) and a preview of the last ``wheelbase/speed`` seconds of
  the estimate (8 points) — what the rear axle is about to meet;
* ``"true"``: :class:`~estimators.wrappers.TrueRoadObservation`, the same layout from the true road (oracle).

Road values are divided by :data:`ROAD_SCALE`. Reward: the environment's documented cost (heave, pitch and roll
accelerations, tire load, travel; default weights). Control: ``semi_active`` (damping 500–6000 N·s/m).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import road_env  # noqa: F401  (registers the ids)

__all__ = [
    "CORNERS",
    "ENV_ID",
    "ROAD_MODES",
    "ROAD_SCALE",
    "SCALES",
    "SENSORS",
    "ResidualAction",
    "ScaleObservation",
    "make_task_env",
    "task_env_kwargs",
]

ENV_ID = "road_env/FullCar-v0"
CORNERS = ("LF", "RF", "LR", "RR")
SENSORS: tuple[str, ...] = (
    "heave_acc",
    "roll_acc",
    "pitch_acc",
    *tuple(f"body_vel_{c}" for c in CORNERS),
    *tuple(f"susp_vel_{c}" for c in CORNERS),
)
#: Divisors of the base channels (about their RMS on class C at 60 km/h, passive car).
SCALES = np.array([1.0, 1.5, 1.0] + [0.1] * 4 + [0.15] * 4, dtype=np.float32)
#: Divisor of the appended road values [m].
ROAD_SCALE = 0.02
ROAD_MODES = ("none", "estimated", "true")
N_PREVIEW = 8


def task_env_kwargs(road_class: Any = ("B", "C"), speed_kmh: Any = (30.0, 100.0), **extra: Any) -> dict:
    """Keywords of the task environment (semi-active full car with :data:`SENSORS`)."""
    return {
        "control": "semi_active",
        "sensors": SENSORS,
        "road_class": road_class,
        "speed_kmh": speed_kmh,
        "sensor_noise": 0.0,
        **extra,
    }


class ResidualAction(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The agent's action is added to a classical controller's action: ``a = clip(a_ctrl + a_agent, −1, 1)``
    (``a_agent = 0`` reproduces the controller). The controller reads the latest ``info["state"]``."""

    def __init__(self, env: gym.Env, controller: str = "skyhook") -> None:
        gym.utils.RecordConstructorArgs.__init__(self, controller=controller)
        gym.Wrapper.__init__(self, env)
        from .controllers import make_controller

        self.controller = make_controller(controller)
        self._state = np.zeros(14)

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._state = info["state"]
        return obs, info

    def step(self, action: Any):
        a = np.asarray(action, dtype=np.float32)
        total = np.clip(self.controller.act(None, {"state": self._state}) + a, -1.0, 1.0)
        obs, r, term, trunc, info = self.env.step(total)
        self._state = info["state"]
        return obs, r, term, trunc, info


class ScaleObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Divide the observation by fixed per-channel factors (declared space scaled alike)."""

    def __init__(self, env: gym.Env, scales: np.ndarray) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scales=scales)
        gym.ObservationWrapper.__init__(self, env)
        self.scales = np.asarray(scales, dtype=np.float32)
        sp = env.observation_space
        self.observation_space = gym.spaces.Box(sp.low / self.scales, sp.high / self.scales, dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return (observation / self.scales).astype(np.float32)


def make_task_env(
    road: str = "none", estimator: Any = None, residual: str | None = None, **kwargs: Any
) -> gym.Env:
    """The task environment for an agent with road information ``road`` in :data:`ROAD_MODES`;
    ``residual="skyhook"`` makes the action a correction of that controller's (:class:`ResidualAction`)."""
    if road not in ROAD_MODES:
        raise ValueError(f"road must be one of {ROAD_MODES}, got {road!r}")
    env = gym.make(ENV_ID, **task_env_kwargs(**kwargs))
    if residual is not None:
        env = ResidualAction(env, residual)
    scales = SCALES
    if road != "none":
        from estimators.wrappers import RoadEstimateObservation, TrueRoadObservation

        if road == "estimated":
            env = RoadEstimateObservation(env, estimator, preview_s="wheelbase", n_preview=N_PREVIEW)
        else:
            env = TrueRoadObservation(env, preview_s="wheelbase", n_preview=N_PREVIEW)
        extra = np.full(2 + N_PREVIEW, ROAD_SCALE, dtype=np.float32)
        extra[1] = 1.0  # the lag [s] stays as it is
        scales = np.concatenate([SCALES, extra])
    return ScaleObservation(env, scales)
