"""The active task as an RL environment: a residual force on the deployable no-preview controller (LQG).

:func:`make_agent_env` stacks, on :func:`agents.active.env.make_active_env`:

* :class:`RawSensors` — the observation's sensor part is what the sensors read (``info["raw_obs"]``, which it
  always sets), not the force-compensated copy that feeds the estimator;
* :class:`ActiveResidual` — the agent's action ``a`` ∈ [−1, 1]⁴ adds ``Δf = 1000 N·a`` per corner to the LQG's
  force, the sum clipped to ±2.5 kN; ``a = 0`` is the LQG;
* :class:`agents.task.WkComfortReward` — reward ``−(Wk heave² + 0.16 pitch² + 0.40 roll² + 10·Σ(F_t/F_s)²/4 +
  Σ(δ/0.1 m)²/4)``: the env's documented cost with the heave term Wk-weighted; tire load and travel enter as
  fixed penalties (the env's default multipliers), their levels are reported beside passive in the table;
* :class:`agents.task.ScaleObservation` — sensors by :data:`agents.task.SCALES`, road values by
  :data:`agents.task.ROAD_SCALE`, speed by 30 m/s.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ..task import ROAD_SCALE, SCALES, ScaleObservation, WkComfortReward
from .env import MAX_FORCE_N, N_POINTS, make_active_env
from .lqg import LQGController

__all__ = ["RESIDUAL_FORCE_N", "ActiveResidual", "RawSensors", "make_agent_env"]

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
    """The agent's action corrects the LQG's force (module docstring)."""

    def __init__(self, env: gym.Env, scale_n: float = RESIDUAL_FORCE_N) -> None:
        super().__init__(env)
        self.base = LQGController(env, max_force_n=MAX_FORCE_N)
        self.scale_n = float(scale_n)
        self._fmax = env.unwrapped.plant.max_force
        self._last: tuple[np.ndarray, dict[str, Any]] | None = None

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.base.reset()
        self._last = (obs, info)
        return obs, info

    def step(self, action: Any):
        obs, info = self._last  # type: ignore[misc]
        f = self.base.act(obs, info).astype(float) * self._fmax
        f = np.clip(f + self.scale_n * np.clip(np.asarray(action, float), -1, 1), -MAX_FORCE_N, MAX_FORCE_N)
        out = self.env.step((f / self._fmax).astype(np.float32))
        self._last = (out[0], out[4])
        return out


def make_agent_env(road: str = "none", **kwargs: Any) -> gym.Env:
    """The RL env of the active task with road information ``road`` (``"none"``, ``"estimated"``, ``"true"``)."""
    env = make_active_env(road, **kwargs)
    env = ActiveResidual(RawSensors(env))
    n_s = len(SCALES)
    extra = env.observation_space.shape[0] - n_s
    scales = SCALES
    if extra:
        road_s = np.full(2 * N_POINTS + 2, ROAD_SCALE, np.float32)
        road_s[-2], road_s[-1] = 1.0, _SPEED_SCALE
        scales = np.concatenate([SCALES, road_s])
    env = WkComfortReward(env)
    scales = np.concatenate([scales, np.ones(env.observation_space.shape[0] - len(scales), np.float32)])
    return ScaleObservation(env, scales)
