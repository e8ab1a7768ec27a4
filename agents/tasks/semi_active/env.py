"""The semi-active task: 7-DOF suspension with realistic sensors, with or without road information.

Every agent and controller sees the same base observation of the env ``sensors``
:data:`agents.observation.SENSORS` (IMU, corner body velocities, suspension velocities and travel) scaled by
fixed factors (:data:`agents.observation.SCALES`). The road variants append (through :mod:`estimators.streaming`):

* ``"none"``: nothing;
* ``"estimated"``: :class:`~estimators.streaming.RoadEstimateObservation` with the shipped linear filter
  (kind ``wiener``, the one the shipped policies were trained on) for the accelerations (front-left road, lag 0)
  and a preview of the last ``wheelbase/speed`` seconds of the estimate (8 points) — what the rear axle is about
  to meet;
* ``"true"``: :class:`~estimators.streaming.TrueRoadObservation`, the same layout from the true road (oracle).

Road values are divided by :data:`agents.observation.ROAD_SCALE`.

Reward (``reward="wk"``, the default): the env's reward hook :class:`~agents.tasks.semi_active.reward.
WkComfortReward` (Wk-weighted heave), whose filter state is appended to the observation
(:class:`agents.observation.RewardStateObservation`); ``reward="env"`` keeps the env's own cost (unweighted
heave acceleration). Control: ``semi_active`` (damping 500–6000 N·s/m).

:func:`make_task_env` builds it; :func:`make_env` is the factory of the Gymnasium id ``road_env/SemiActive-v0``
(classes B and C, 30–100 km/h, unscaled sensors first so that ``estimators.streaming`` wrappers can be added).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import road_env  # noqa: F401  (registers the ids)
from road_env.validation import positive
from road_env.vehicle import build_model

from ...observation import (
    ROAD_SCALE,
    SCALES,
    SENSORS,
    RewardStateObservation,
    ScaleObservation,
    appended_scales,
)
from .controllers import C_MAX, C_MIN, damping_to_action, divide_by_velocity, make_controller
from .reward import use_wk_reward

__all__ = [
    "ACTIONS",
    "ENV_ID",
    "FORCE_SCALE_N",
    "REWARDS",
    "ROAD_MODES",
    "ResidualAction",
    "make_env",
    "make_task_env",
    "task_env_kwargs",
]

#: The car env the task is built on.
ENV_ID = "road_env/FullCar-v0"
ROAD_MODES = ("none", "estimated", "true")
REWARDS = ("wk", "env")
ACTIONS = ("damping", "force")
#: Force per unit agent action of a force-command residual [N] (about 2–3× the RMS damper force on class C).
FORCE_SCALE_N = 1000.0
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
    """The agent's action corrects a classical controller's, as a damping or as a force command.

    ``action="damping"``: ``a = clip(a_ctrl + a_agent, −1, 1)`` in the env's damping actions.
    ``action="force"``: the agent commands a damper force correction ``Δf = F·a_agent`` (``F`` =
    :data:`FORCE_SCALE_N` per corner) on top of the controller's damper force ``f_ctrl = −c_ctrl·v_rel``, and
    the damper is set to realise the total as far as it can, ``c = clip(−(f_ctrl + Δf)/v_rel, c_min, c_max)``
    (the clipped-optimal law; a policy linear in the state then is a clipped linear state feedback, which a
    damping action can only express through the division by ``v_rel``). ``controller=None`` with a force
    action has no base (``f_ctrl = 0``). In both, ``a_agent = 0`` reproduces the controller. ``scale``
    (> 0) multiplies the agent's action first: a scale below 1 bounds how far the agent can move from the
    controller (residual policy learning). The controller and ``v_rel = D ż`` read the latest
    ``info["state"]``.
    """

    def __init__(
        self, env: gym.Env, controller: str | None = "skyhook", action: str = "damping", scale: float = 1.0
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, controller=controller, action=action, scale=scale)
        gym.Wrapper.__init__(self, env)
        self.scale = positive("scale", scale, "1")
        if action not in ACTIONS:
            raise ValueError(f"action must be one of {ACTIONS}, got {action!r}")
        if controller is None and action == "damping":
            raise ValueError("a damping residual needs a controller; give controller= or action='force'")
        self.controller = None if controller is None else make_controller(controller)
        self.mode = action
        self._model = build_model("full")
        self._D = np.asarray(self._model.D)
        self._state = np.zeros(self._model.n_states)

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._state = info["state"]
        return obs, info

    def command(self, action: Any) -> np.ndarray:
        """The env action (damping command in [−1, 1]) for the agent's ``action`` in the current state."""
        a = self.scale * np.asarray(action, dtype=np.float64)
        info = {"state": self._state}
        if self.mode == "damping":
            return np.clip(self.controller.act(None, info) + a, -1.0, 1.0).astype(np.float32)
        v_rel = self._D @ self._model.split_state(self._state)[1]
        c_ctrl = 0.0 if self.controller is None else self.controller.damping(self._state)
        force = -c_ctrl * v_rel + FORCE_SCALE_N * a
        return damping_to_action(np.clip(divide_by_velocity(-force, v_rel), C_MIN, C_MAX))

    def step(self, action: Any):
        obs, r, term, trunc, info = self.env.step(self.command(action))
        self._state = info["state"]
        return obs, r, term, trunc, info


def make_task_env(
    road: str = "none",
    estimator: Any = None,
    residual: str | None = None,
    reward: str = "wk",
    action: str = "damping",
    residual_scale: float = 1.0,
    scale_observation: bool = True,
    **kwargs: Any,
) -> gym.Env:
    """The task environment for an agent with road information ``road`` in :data:`ROAD_MODES`;
    ``residual="skyhook"`` makes the action a correction of that controller's (:class:`ResidualAction`);
    ``reward`` in :data:`REWARDS` (``"wk"``: the reward hook
    :class:`~agents.tasks.semi_active.reward.WkComfortReward`); ``action`` in :data:`ACTIONS` (``"force"``:
    force-command residual, also without a controller); ``residual_scale`` bounds the correction
    (:class:`ResidualAction` ``scale``); ``scale_observation``: divide by the fixed scales (what the agents
    read) — ``False`` keeps the sensors in SI units."""
    if road not in ROAD_MODES:
        raise ValueError(f"road must be one of {ROAD_MODES}, got {road!r}")
    if reward not in REWARDS:
        raise ValueError(f"reward must be one of {REWARDS}, got {reward!r}")
    env = gym.make(ENV_ID, **task_env_kwargs(**kwargs))
    if residual is not None or action != "damping":
        env = ResidualAction(env, residual, action, residual_scale)
    scales = SCALES
    if road != "none":
        from estimators.streaming import RoadEstimateObservation, TrueRoadObservation

        if road == "estimated":
            if estimator is None:
                # the shipped policies were trained on the linear filter's output: pinned, so that they keep
                # seeing what they were trained on when the measured default kind changes
                from estimators.defaults import select_default
                from estimators.streaming.features import env_settings

                estimator = select_default(env_settings(env).sensors, lag="shortest", kind="wiener")
            env = RoadEstimateObservation(env, estimator, preview_s="wheelbase", n_preview=N_PREVIEW)
        else:
            env = TrueRoadObservation(env, preview_s="wheelbase", n_preview=N_PREVIEW)
        extra = np.full(2 + N_PREVIEW, ROAD_SCALE, dtype=np.float32)
        extra[1] = 1.0  # the lag [s] stays as it is
        scales = np.concatenate([SCALES, extra])
    if reward == "wk":
        use_wk_reward(env)
        env = RewardStateObservation(env)
    return ScaleObservation(env, appended_scales(env, scales)) if scale_observation else env


def make_env(road: str = "none", **kwargs: Any) -> gym.Env:
    """``gym.make("road_env/SemiActive-v0", **kwargs)``: :func:`make_task_env` with the Wk reward and the
    observation in SI units (sensors, then any road values, then the Wk filter state)."""
    return make_task_env(road, **{"scale_observation": False, **kwargs})
