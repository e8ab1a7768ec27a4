"""The active task as an RL environment: a residual force on the deployable no-preview controller (LQG).

:func:`make_agent_env` stacks, on :func:`agents.tasks.active_preview.env.make_active_env`:

* :class:`RawSensors` — the observation's sensor part is what the sensors read (``info["raw_obs"]``, which it
  always sets), not the force-compensated copy that feeds the estimator;
* :class:`ActiveResidual` — the agent's action ``a`` ∈ [−1, 1]⁴ adds ``Δf = 1000 N·a`` per corner to the LQG's
  force, the sum clipped to ±2.5 kN; ``a = 0`` is the LQG of the table's "no road" row, with its tuned tire/travel
  multipliers (:data:`~agents.tasks.active_preview.reward.BASE_LQ_ROW`);
* the reward hook :class:`~agents.tasks.active_preview.reward.ActivePreviewReward` (Wk heave, the constrained
  tire/travel multipliers, optionally their Lagrangian update) and its Wk filter state appended to the
  observation (:class:`agents.observation.RewardStateObservation`);
* :class:`agents.observation.ScaleObservation` — sensors by :data:`agents.observation.SCALES`, road values by
  :data:`agents.observation.ROAD_SCALE`, speed by 30 m/s (``scale_observation=False``: SI units).

:func:`make_env` is the factory of the Gymnasium id ``road_env/ActivePreview-v0`` (training conditions
:data:`ACTIVE_TRAIN_ENV`, observation in SI units).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ...observation import ROAD_SCALE, SCALES, RewardStateObservation, ScaleObservation, appended_scales
from .conditions import ACTIVE_TRAIN_ENV
from .env import MAX_FORCE_N, N_POINTS, ShuffledPreview, make_active_env
from .lqg import LQGController
from .reward import BASE_LQ_ROW, ActivePreviewReward, constraint_multipliers
from .tuning import load_weights

__all__ = [
    "ACTIVE_TRAIN_ENV",
    "RESIDUAL_FORCE_N",
    "ActiveResidual",
    "RawSensors",
    "make_agent_env",
    "make_env",
]

#: Force per unit agent action [N].
RESIDUAL_FORCE_N = 1000.0
_SPEED_SCALE = 30.0


class RawSensors(gym.Wrapper):
    """Put the uncompensated sensor readings (``info["raw_obs"]``, where present) back into the observation."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._n = len(env.unwrapped.plant.sensors)

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        info["raw_obs"] = obs[: self._n].copy()  # no force has acted yet: nothing to compensate
        return obs, info

    def step(self, action: Any):
        obs, r, term, trunc, info = self.env.step(action)
        if "raw_obs" in info:
            obs = obs.copy()
            obs[: self._n] = info["raw_obs"]
        else:
            info["raw_obs"] = obs[: self._n].copy()
        return obs, r, term, trunc, info


class ActiveResidual(gym.Wrapper):
    """The agent's action corrects the LQG's force (module docstring); ``weights``: the LQG's LQ weights (None:
    :data:`BASE_LQ_ROW`'s tuned ones at the env's speed)."""

    def __init__(
        self, env: gym.Env, scale_n: float = RESIDUAL_FORCE_N, weights: dict[str, float] | None = None
    ) -> None:
        super().__init__(env)
        if weights is None:
            lo, hi = env.unwrapped.config.speed_kmh  # (low, high) [km/h]
            if abs(hi - lo) > 1e-9:
                raise ValueError(f"the base LQG is tuned at one speed; got {lo:g}–{hi:g} km/h")
            weights = load_weights(BASE_LQ_ROW, lo)
        self.base = LQGController(env, max_force_n=MAX_FORCE_N, weights=weights)
        self.scale_n = float(scale_n)
        self._fmax = env.unwrapped.plant.max_force
        self._last: tuple[np.ndarray, dict[str, Any]] | None = None
        self._base_f: np.ndarray | None = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.base.reset()
        self._last = (obs, info)
        self._base_f = None
        return obs, info

    @property
    def last(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The observation and info (below this wrapper) the next step's forces are computed from."""
        if self._last is None:
            raise RuntimeError("reset() first")
        return self._last

    def base_force(self) -> np.ndarray:
        """The LQG's force [N] for the next step (computed once; the step uses the same value)."""
        if self._base_f is None:
            obs, info = self.last
            self._base_f = self.base.act(obs, info).astype(float) * self._fmax
        return self._base_f

    def step(self, action: Any):
        f = self.base_force()
        self._base_f = None
        f = np.clip(f + self.scale_n * np.clip(np.asarray(action, float), -1, 1), -MAX_FORCE_N, MAX_FORCE_N)
        out = self.env.step((f / self._fmax).astype(np.float32))
        self._last = (out[0], out[4])
        return out


def make_agent_env(
    road: str = "none",
    *,
    constrained: bool = True,
    lagrangian_step: float | None = None,
    shuffle: bool = False,
    scale_observation: bool = True,
    **kwargs: Any,
) -> gym.Env:
    """The RL env of the active task with road information ``road`` (``"none"``, ``"estimated"``, ``"true"``).

    ``constrained``: the reward carries the tuned tire/travel multipliers
    (:func:`~agents.tasks.active_preview.reward.constraint_multipliers`, at the single ``speed_kmh`` given;
    default 60 km/h); ``False`` or an explicit ``reward_weights`` keyword (the env's) keeps the env's weights.
    ``lagrangian_step``: the multipliers start there and are updated at every episode end (training).
    ``shuffle``: the preview buffer of a random earlier time (:class:`~agents.tasks.active_preview.env.
    ShuffledPreview`, seed 7 as in the table; for the timing check of the agents).
    """
    multipliers = None
    if constrained and "reward_weights" not in kwargs:
        speed = kwargs.get("speed_kmh", 60.0)
        if not isinstance(speed, int | float):
            raise ValueError(f"constrained reward needs one speed_kmh, got {speed!r}; pass reward_weights")
        multipliers = constraint_multipliers(road, float(speed))
    env = make_active_env(road, **kwargs)
    if shuffle:
        if road == "none":
            raise ValueError("shuffle needs a preview buffer (road 'estimated' or 'true')")
        env = ShuffledPreview(env, seed=7)
    env = ActiveResidual(RawSensors(env))
    extra = env.observation_space.shape[0] - len(SCALES)
    scales = SCALES
    if extra:
        road_s = np.full(2 * N_POINTS + 2, ROAD_SCALE, np.float32)
        road_s[-2], road_s[-1] = 1.0, _SPEED_SCALE
        scales = np.concatenate([SCALES, road_s])
    env.unwrapped.reward_hook = ActivePreviewReward(env, multipliers, lagrangian_step)
    env = RewardStateObservation(env)
    return ScaleObservation(env, appended_scales(env, scales)) if scale_observation else env


def make_env(road: str = "none", **kwargs: Any) -> gym.Env:
    """``gym.make("road_env/ActivePreview-v0", **kwargs)``: :func:`make_agent_env` in the training conditions
    :data:`ACTIVE_TRAIN_ENV` with the observation in SI units (sensors first, then any preview, then the Wk
    filter state), so that an :mod:`estimators.streaming` wrapper can read the sensors."""
    return make_agent_env(road, **{**ACTIVE_TRAIN_ENV, "scale_observation": False, **kwargs})
