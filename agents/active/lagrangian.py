"""Tire-load and travel multipliers updated during training (a Lagrangian on the two constraints).

The fixed multipliers of the agent's reward (:func:`agents.active.agent_env.constraint_reward_weights`) are the
ones that hold the *LQ* with the same road information at passive tire load and travel; an agent with another
policy may spend more of either (a first set of residual agents used 1.3× the passive travel with them). This
wrapper makes the multipliers dual variables: at the end of every episode it compares the episode's RMS dynamic
tire load and RMS travel with the passive car's on the *same* road (the episode's road run through the passive
plant, :meth:`road_env.envs.plant.Plant.passive_rollout`) and updates each multiplier multiplicatively,
``λ ← λ·exp(step·(ratio − 1))`` (dual ascent in log λ, so λ stays positive), within ``[λ₀/bounds, λ₀·bounds]``.
The reward is the env's with the two terms re-weighted: ``−(Σ other terms + λ_tire·t_tire + λ_travel·t_travel)``
with ``t`` the unit-weight terms. The multipliers and ratios are in ``info["lagrangian"]`` at episode ends.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["LagrangianConstraints"]

_TERMS = ("tire_load", "susp_travel")


class LagrangianConstraints(gym.Wrapper):
    """Dual-ascent multipliers on tire load and travel (module docstring); ``step`` > 0, ``bounds`` > 1."""

    def __init__(self, env: gym.Env, step: float = 0.5, bounds: float = 20.0) -> None:
        super().__init__(env)
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"step must be a positive number, got {step!r}")
        if not (np.isfinite(bounds) and bounds > 1):
            raise ValueError(f"bounds must be a number above 1, got {bounds!r}")
        base = env.unwrapped
        self.step_size, self.bounds = float(step), float(bounds)
        self._w = {t: float(base.config.weights[t]) for t in _TERMS}
        self.lam0 = dict(self._w)
        self.lam = dict(self._w)
        cfg = base.config
        self._passive = gym.make(
            "road_env/FullCar-v0", control="passive", sensors=cfg.sensors, duration_s=cfg.duration_s,
            reward_weights=dict(cfg.weights),
        ).unwrapped.plant  # fmt: skip
        self._sums = dict.fromkeys(_TERMS, 0.0)
        self._ref = dict.fromkeys(_TERMS, 1.0)
        self._n = 0

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        p = self._passive
        ep = self.env.unwrapped._episode
        _, Y = p.passive_rollout(ep)
        cost = p.reward(Y[:, p.reward_slice])
        for t in _TERMS:
            col = list(p.reward_terms).index(t)
            self._ref[t] = float(np.mean(cost[1:, col])) / self._w[t]  # passive mean-square, unit weight
        self._sums = dict.fromkeys(_TERMS, 0.0)
        self._n = 0
        return obs, info

    def step(self, action: Any):
        obs, _, term, trunc, info = self.env.step(action)
        terms = info["reward_terms"]
        unit = {t: terms[t] / self._w[t] for t in _TERMS}
        cost = sum(v for k, v in terms.items() if k not in _TERMS) + sum(
            self.lam[t] * unit[t] for t in _TERMS
        )
        for t in _TERMS:
            self._sums[t] += unit[t]
        self._n += 1
        if term or trunc:
            ratios = {t: float(np.sqrt(self._sums[t] / self._n / max(self._ref[t], 1e-30))) for t in _TERMS}
            for t in _TERMS:
                lam = self.lam[t] * float(np.exp(self.step_size * (ratios[t] - 1.0)))
                self.lam[t] = float(np.clip(lam, self.lam0[t] / self.bounds, self.lam0[t] * self.bounds))
            info = {**info, "lagrangian": {"multipliers": dict(self.lam), "ratios": ratios}}
        return obs, -float(cost), term, trunc, info
