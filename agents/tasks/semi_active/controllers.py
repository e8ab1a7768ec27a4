"""Classical semi-active controllers: passive, skyhook, groundhook, hybrid (per corner, from the state).

They read ``info["state"]`` (generalized displacements then velocities, ``docs/physics.md``) and the model's maps:
body corner velocity ``v_b = T ż_body``, wheel velocity ``v_w``, suspension velocity ``v_rel = D ż = v_b − v_w``
(body minus wheel; the damper force on the body is ``−c·v_rel``). Continuous skyhook:
``c = clip(c_sky·v_b/v_rel, c_min, c_max)`` when ``v_b·v_rel > 0``, else ``c_min``. Groundhook (the damper
force on the wheel is ``+c·v_rel``; the ideal is ``−c_gnd·v_w``): ``c = clip(−c_gnd·v_w/v_rel, ...)`` when
``v_w·v_rel < 0``, else ``c_min``. Hybrid: ``c = clip((α·c_sky·σ_sky + (1−α)·c_gnd·σ_gnd)/v_rel, ...)`` with
``σ_sky = v_b`` where ``v_b·v_rel > 0`` (else 0) and ``σ_gnd = −v_w`` where ``v_w·v_rel < 0`` (else 0).
Actions map damping linearly: ``a = 2 (c − 500)/5500 − 1`` (:data:`road_env.envs.config.SEMI_ACTIVE_DAMPING`).

Gains: :data:`DEFAULT_GAINS`, from :func:`agents.tasks.semi_active.table.tune_controllers` — a grid search on training seeds
0–3, classes B and C at 60 km/h: skyhook and hybrid minimise the Wk-weighted RMS heave acceleration subject to
an RMS dynamic tire load at most 10 % above passive (c_sky ∈ {1000 … 10000}: 2000 N·s/m, Wk 0.362 vs passive
0.662 m/s², tire +9 %); groundhook minimises the
tire load (c_gnd 2000: −2 % tire load); hybrid: c_sky 3000, c_gnd 2000, α 0.8 (Wk 0.378, tire +4 %).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from road_env.envs.config import SEMI_ACTIVE_DAMPING
from road_env.vehicle import build_model

__all__ = [
    "DEFAULT_GAINS",
    "Controller",
    "GroundhookController",
    "HybridController",
    "PassiveController",
    "SkyhookController",
    "damping_to_action",
    "divide_by_velocity",
    "make_controller",
]

C_MIN, C_MAX = SEMI_ACTIVE_DAMPING
_EPS = 1e-9

#: Tuned gains [N·s/m] (see the module docstring).
DEFAULT_GAINS: dict[str, dict[str, float]] = {
    "skyhook": {"c_sky": 2000.0},
    "groundhook": {"c_gnd": 2000.0},
    "hybrid": {"c_sky": 3000.0, "c_gnd": 2000.0, "alpha": 0.8},
}


def damping_to_action(c: np.ndarray) -> np.ndarray:
    """Damping rates [N·s/m] → semi-active actions in [−1, 1] (rates clipped to the damper range)."""
    c = np.clip(np.asarray(c, dtype=np.float64), C_MIN, C_MAX)
    return (2.0 * (c - C_MIN) / (C_MAX - C_MIN) - 1.0).astype(np.float32)


@dataclass
class Controller:
    """Base: ``damping(state)`` → (…, 4) rates; ``act(obs, info)`` → action (works batched too)."""

    def __post_init__(self) -> None:
        self.model = build_model("full")
        self.D = np.asarray(self.model.D)  # (4, 7): suspension deflection = D z (body corner minus wheel)
        self.T = np.asarray(self.model.T)  # body corner map (4, 3)
        self.c_passive = np.asarray(self.model.c_susp, dtype=np.float64)

    def velocities(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Body-corner, wheel and suspension velocities (each (..., 4)) [m/s] of ``state``."""
        _, zd = self.model.split_state(np.asarray(state, dtype=np.float64))
        n_c = self.model.n_corners
        v_w = zd[..., :n_c]
        v_b = zd[..., n_c:] @ self.T.T
        return v_b, v_w, v_b - v_w

    def damping(self, state: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        return damping_to_action(self.damping(info["state"]))

    def reset(self) -> None:
        """Controllers are memoryless; kept for a uniform interface."""


@dataclass
class PassiveController(Controller):
    """The paper's dampers (2845 front, 3340 rear N·s/m)."""

    def damping(self, state: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.c_passive, (*np.shape(state)[:-1], 4)).copy()


def divide_by_velocity(num: Any, v_rel: Any) -> np.ndarray:
    """``num / v_rel`` with suspension velocities below 1e-9 m/s replaced by 1e-9 (at rest a damper gives no
    force whatever its rate; this keeps the rate finite). The one guarded division of the package."""
    v = np.asarray(v_rel, dtype=np.float64)
    return np.asarray(num, dtype=np.float64) / np.where(np.abs(v) < _EPS, _EPS, v)


@dataclass
class SkyhookController(Controller):
    c_sky: float = DEFAULT_GAINS["skyhook"]["c_sky"]

    def damping(self, state: np.ndarray) -> np.ndarray:
        v_b, _, v_rel = self.velocities(state)
        c = np.where(v_b * v_rel > 0, divide_by_velocity(self.c_sky * v_b, v_rel), C_MIN)
        return np.clip(c, C_MIN, C_MAX)


@dataclass
class GroundhookController(Controller):
    c_gnd: float = DEFAULT_GAINS["groundhook"]["c_gnd"]

    def damping(self, state: np.ndarray) -> np.ndarray:
        _, v_w, v_rel = self.velocities(state)
        c = np.where(v_w * v_rel < 0, divide_by_velocity(-self.c_gnd * v_w, v_rel), C_MIN)
        return np.clip(c, C_MIN, C_MAX)


@dataclass
class HybridController(Controller):
    c_sky: float = DEFAULT_GAINS["hybrid"]["c_sky"]
    c_gnd: float = DEFAULT_GAINS["hybrid"]["c_gnd"]
    alpha: float = DEFAULT_GAINS["hybrid"]["alpha"]

    def damping(self, state: np.ndarray) -> np.ndarray:
        v_b, v_w, v_rel = self.velocities(state)
        s_sky = np.where(v_b * v_rel > 0, v_b, 0.0)
        s_gnd = np.where(v_w * v_rel < 0, -v_w, 0.0)
        num = self.alpha * self.c_sky * s_sky + (1.0 - self.alpha) * self.c_gnd * s_gnd
        c = np.where(np.abs(num) > 0, divide_by_velocity(num, v_rel), C_MIN)
        return np.clip(c, C_MIN, C_MAX)


_KINDS = {
    "passive": PassiveController,
    "skyhook": SkyhookController,
    "groundhook": GroundhookController,
    "hybrid": HybridController,
}


def make_controller(name: str, **gains: float) -> Controller:
    """A classical controller by name (``passive``, ``skyhook``, ``groundhook``, ``hybrid``)."""
    if name not in _KINDS:
        raise ValueError(f"unknown controller {name!r}; choose one of {list(_KINDS)}")
    return _KINDS[name](**gains)
