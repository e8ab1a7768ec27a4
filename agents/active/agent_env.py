"""The active task as an RL environment: a residual force on the deployable no-preview controller (LQG).

:func:`make_agent_env` stacks, on :func:`agents.active.env.make_active_env`:

* :class:`RawSensors` — the observation's sensor part is what the sensors read (``info["raw_obs"]``, which it
  always sets), not the force-compensated copy that feeds the estimator;
* :class:`ActiveResidual` — the agent's action ``a`` ∈ [−1, 1]⁴ adds ``Δf = 1000 N·a`` per corner to the LQG's
  force, the sum clipped to ±2.5 kN; ``a = 0`` is the LQG of the table's "no road" row, with its tuned tire/travel
  multipliers (:data:`BASE_LQ_ROW`; a first version used the LQG's untuned default weights, whose travel is
  1.4× passive, so the agents started from a controller that breaks the constraint they are held to);
* :class:`agents.task.WkComfortReward` — reward ``−(Wk heave² + 0.16 pitch² + 0.40 roll² + 4 w_tire²·Σ(F_t/F_s)²/4
  + 4 w_travel²·Σ(δ/0.1 m)²/4)``: the preview LQ's cost (:mod:`agents.active.lq_preview`, without its tiny force
  term) in the env's reward terms, whose tire and travel terms are means over the four corners, hence the factor
  4. ``w_tire``, ``w_travel`` are the tuned Lagrange multipliers (:mod:`agents.active.tuning`) of the LQ with the
  same information (:func:`constraint_reward_weights`), so the agent is held to passive tire load and travel like
  its oracle (the env's default multipliers, 10 and 1, let a first set of agents use 6–9× the passive travel);
* :class:`agents.task.ScaleObservation` — sensors by :data:`agents.task.SCALES`, road values by
  :data:`agents.task.ROAD_SCALE`, speed by 30 m/s.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ..task import ROAD_SCALE, SCALES, ScaleObservation, WkComfortReward
from .env import MAX_FORCE_N, N_POINTS, ShuffledPreview, make_active_env
from .lqg import LQGController

__all__ = ["AGENT_LQ_ROW", "BASE_LQ_ROW", "RESIDUAL_FORCE_N", "ActiveResidual", "RawSensors", "constraint_reward_weights",
           "make_agent_env"]  # fmt: skip

#: The table row whose controller (and tuned multipliers) the agent corrects: the deployable no-preview LQG.
BASE_LQ_ROW = "ctrl=lqg,road=none"
#: Force per unit agent action [N].
RESIDUAL_FORCE_N = 1000.0
_SPEED_SCALE = 30.0
#: The LQ row of :mod:`agents.active.table` with the same road information as the agent, whose tuned
#: tire/travel multipliers the agent's reward uses (no road: the LQG it corrects).
AGENT_LQ_ROW: dict[str, str] = {
    "none": BASE_LQ_ROW,
    "estimated": "ctrl=lq,lag=0.0,preview=buffer,road=estimated",
    "true": "ctrl=lq,lag=0.0,preview=buffer,road=true",
}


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
            from .tuning import load_weights

            lo, hi = (3.6 * v for v in env.unwrapped.config.speed_range)  # [m/s] → [km/h]
            if abs(hi - lo) > 1e-9:
                raise ValueError(f"the base LQG is tuned at one speed; got {lo:g}–{hi:g} km/h")
            weights = load_weights(BASE_LQ_ROW, round(lo, 6))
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


def constraint_reward_weights(road: str, speed_kmh: float) -> dict[str, float]:
    """The env ``reward_weights`` that put the tuned tire/travel multipliers of :data:`AGENT_LQ_ROW` ``[road]``
    at ``speed_kmh`` into the reward (module docstring): ``{"tire_load": 4 w_tire², "susp_travel": 4 w_travel²}``.
    """
    from .tuning import load_weights

    if road not in AGENT_LQ_ROW:
        raise ValueError(f"road must be one of {tuple(AGENT_LQ_ROW)}, got {road!r}")
    w = load_weights(AGENT_LQ_ROW[road], float(speed_kmh))
    return {"tire_load": 4.0 * w["tire"] ** 2, "susp_travel": 4.0 * w["travel"] ** 2}


def make_agent_env(
    road: str = "none",
    *,
    constrained: bool = True,
    lagrangian_step: float | None = None,
    shuffle: bool = False,
    **kwargs: Any,
) -> gym.Env:
    """The RL env of the active task with road information ``road`` (``"none"``, ``"estimated"``, ``"true"``).

    ``constrained``: the reward carries the tuned tire/travel multipliers (:func:`constraint_reward_weights`, at
    the single ``speed_kmh`` given; default 60 km/h); ``False`` keeps the env's default weights. An explicit
    ``reward_weights`` keyword overrides both. ``lagrangian_step``: the multipliers start there and are updated
    at every episode end (:class:`~agents.active.lagrangian.LagrangianConstraints`, for training).
    ``shuffle``: the preview buffer of a random earlier time (:class:`~agents.active.env.ShuffledPreview`, seed
    7 as in the table; for the timing check of the agents).
    """
    if constrained and "reward_weights" not in kwargs:
        speed = kwargs.get("speed_kmh", 60.0)
        if not isinstance(speed, int | float):
            raise ValueError(f"constrained reward needs one speed_kmh, got {speed!r}; pass reward_weights")
        kwargs["reward_weights"] = constraint_reward_weights(road, float(speed))
    env = make_active_env(road, **kwargs)
    if shuffle:
        if road == "none":
            raise ValueError("shuffle needs a preview buffer (road 'estimated' or 'true')")
        env = ShuffledPreview(env, seed=7)
    env = ActiveResidual(RawSensors(env))
    n_s = len(SCALES)
    extra = env.observation_space.shape[0] - n_s
    scales = SCALES
    if extra:
        road_s = np.full(2 * N_POINTS + 2, ROAD_SCALE, np.float32)
        road_s[-2], road_s[-1] = 1.0, _SPEED_SCALE
        scales = np.concatenate([SCALES, road_s])
    env = WkComfortReward(env)
    if lagrangian_step is not None:
        from .lagrangian import LagrangianConstraints

        env = LagrangianConstraints(env, step=lagrangian_step)
    scales = np.concatenate([scales, np.ones(env.observation_space.shape[0] - len(scales), np.float32)])
    return ScaleObservation(env, scales)
