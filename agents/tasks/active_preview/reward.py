"""The reward of the active-preview task, as the env's reward hook (``RoadEnv.reward_hook``): the one place to
change it.

``reward = −(Wk heave² + 0.16 pitch² + 0.40 roll² + λ_tire·t_tire + λ_travel·t_travel)``, with ``t`` the env's
tire-load and travel terms at unit weight (means over the four corners of ``(F_t/F_s)²`` and ``(δ/0.1 m)²``) and
the heave term Wk-weighted (``w_heave·w²``, ``w`` the heave acceleration through the ISO 2631-1 Wk filter
:class:`agents.comfort.WkFilter`, from rest at each reset; ``info["wk_heave_acc"]`` is ``w``; the filter's state,
:attr:`ActivePreviewReward.state`, is appended to the observation). It is the preview LQ's cost
(:mod:`~agents.tasks.active_preview.lq_preview`, without its tiny force term) in the env's reward terms, whose
tire and travel terms are corner means, hence the factor 4 in the multipliers ``λ = 4 w²``.

* **Constrained multipliers** (:func:`constraint_multipliers`): ``w_tire``, ``w_travel`` are the tuned Lagrange
  multipliers (:mod:`~agents.tasks.active_preview.tuning`) of the LQ row of the table with the same road
  information (:data:`AGENT_LQ_ROW`), so the agent is held to passive tire load and travel like its oracle.
* **Lagrangian update** (``lagrangian_step``, for training): the multipliers become dual variables. At the end
  of every episode the episode's RMS dynamic tire load and RMS travel are compared with the passive car's on the
  *same* road (the episode's road run through the passive plant,
  :meth:`road_env.envs.plant.Plant.passive_rollout`) and each multiplier is updated multiplicatively,
  ``λ ← λ·exp(step·(ratio − 1))`` (dual ascent in log λ, so λ stays positive), within ``[λ₀/bounds, λ₀·bounds]``;
  the multipliers and ratios are in ``info["lagrangian"]`` at episode ends.

``info["reward_terms"]`` holds the terms the reward sums (heave Wk-weighted, tire and travel times their λ) and
``info["reward_weights"]`` the weight of each (the env's, with the λ of the step), so a term divided by its weight
is the unit quantity whatever the multipliers (:func:`agents.rollout.active_metrics` reads it so).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ...comfort import WkFilter
from .tuning import load_weights

__all__ = [
    "AGENT_LQ_ROW",
    "BASE_LQ_ROW",
    "CONSTRAINED_TERMS",
    "ActivePreviewReward",
    "constraint_multipliers",
]

#: The table row whose controller (and tuned multipliers) the agent corrects: the deployable no-preview LQG.
BASE_LQ_ROW = "ctrl=lqg,road=none"
#: The LQ row of the table with the same road information as the agent, whose tuned tire/travel multipliers
#: the agent's reward uses (no road: the LQG it corrects).
AGENT_LQ_ROW: dict[str, str] = {
    "none": BASE_LQ_ROW,
    "estimated": "ctrl=lq,lag=0.0,preview=buffer,road=estimated",
    "true": "ctrl=lq,lag=0.0,preview=buffer,road=true",
}
#: The reward terms whose weights are the constraint multipliers.
CONSTRAINED_TERMS = ("tire_load", "susp_travel")


def constraint_multipliers(road: str, speed_kmh: float) -> dict[str, float]:
    """The multipliers of :data:`AGENT_LQ_ROW` ``[road]`` at ``speed_kmh``: ``{"tire_load": 4 w_tire²,
    "susp_travel": 4 w_travel²}`` (module docstring)."""
    if road not in AGENT_LQ_ROW:
        raise ValueError(f"road must be one of {tuple(AGENT_LQ_ROW)}, got {road!r}")
    w = load_weights(AGENT_LQ_ROW[road], float(speed_kmh))
    return {"tire_load": 4.0 * w["tire"] ** 2, "susp_travel": 4.0 * w["travel"] ** 2}


class ActivePreviewReward:
    """Reward hook of the active task (module docstring). ``multipliers``: λ of :data:`CONSTRAINED_TERMS` (None:
    the env's own weights); ``lagrangian_step`` > 0: update them at episode ends, ``bounds`` > 1."""

    def __init__(
        self,
        env: Any,
        multipliers: dict[str, float] | None = None,
        lagrangian_step: float | None = None,
        bounds: float = 20.0,
    ) -> None:
        cfg = env.unwrapped.config
        self._i_heave = list(cfg.sensors).index("heave_acc")
        self._w_heave = cfg.weights["heave_acc"]
        self.wk = WkFilter(1.0 / cfg.dt)
        self._w = {t: float(cfg.weights[t]) for t in CONSTRAINED_TERMS}  # the env's weights of the terms
        self._weights = dict(cfg.weights)
        self.lam0 = {t: float((multipliers or self._w)[t]) for t in CONSTRAINED_TERMS}
        self.lam = dict(self.lam0)
        self.step_size: float | None = None
        if lagrangian_step is not None:
            if not (np.isfinite(lagrangian_step) and lagrangian_step > 0):
                raise ValueError(f"lagrangian_step must be a positive number, got {lagrangian_step!r}")
            if not (np.isfinite(bounds) and bounds > 1):
                raise ValueError(f"bounds must be a number above 1, got {bounds!r}")
            self.step_size = float(lagrangian_step)
            self._passive = gym.make(
                "road_env/FullCar-v0", control="passive", sensors=cfg.sensors, duration_s=cfg.duration_s,
                reward_weights=dict(cfg.weights),
            ).unwrapped.plant  # fmt: skip
        self.bounds = float(bounds)
        self._sums = dict.fromkeys(CONSTRAINED_TERMS, 0.0)
        self._ref = dict.fromkeys(CONSTRAINED_TERMS, 1.0)
        self._n = 0
        self._n_total = 0

    @property
    def state(self) -> np.ndarray:
        """The Wk filter's normalised state."""
        return self.wk.state

    def reset(self, env: Any, obs: np.ndarray, info: dict[str, Any]) -> None:
        self.wk.reset()
        self._sums = dict.fromkeys(CONSTRAINED_TERMS, 0.0)
        self._n = 0
        self._n_total = env.plant.n_steps
        if self.step_size is None:
            return
        p = self._passive
        _, Y = p.passive_rollout(env.episode)
        cost = p.reward(Y[:, p.reward_slice])
        for t in CONSTRAINED_TERMS:
            col = list(p.reward_terms).index(t)
            self._ref[t] = float(np.mean(cost[1:, col])) / self._w[t]  # passive mean-square, unit weight

    def __call__(self, obs: np.ndarray, info: dict[str, Any]) -> float:
        w = self.wk.step(float(obs[self._i_heave]))
        terms = dict(info["reward_terms"])
        terms["heave_acc"] = self._w_heave * w * w
        info["reward_terms"] = terms
        info["wk_heave_acc"] = w
        unit = {t: terms[t] / self._w[t] for t in CONSTRAINED_TERMS}
        for t in CONSTRAINED_TERMS:
            terms[t] = self.lam[t] * unit[t]
        info["reward_weights"] = {**self._weights, **self.lam}
        if self.step_size is not None:
            self._update(unit, info)
        return -float(sum(terms.values()))

    def _update(self, unit: dict[str, float], info: dict[str, Any]) -> None:
        """Accumulate the unit terms; at the episode's last step, the dual-ascent update (module docstring)."""
        for t in CONSTRAINED_TERMS:
            self._sums[t] += unit[t]
        self._n += 1
        if self._n < self._n_total:
            return
        ratios = {
            t: float(np.sqrt(self._sums[t] / self._n / max(self._ref[t], 1e-30))) for t in CONSTRAINED_TERMS
        }
        for t in CONSTRAINED_TERMS:
            lam = self.lam[t] * float(np.exp(self.step_size * (ratios[t] - 1.0)))  # type: ignore[operator]
            self.lam[t] = float(np.clip(lam, self.lam0[t] / self.bounds, self.lam0[t] * self.bounds))
        info["lagrangian"] = {"multipliers": dict(self.lam), "ratios": ratios}
