"""Clipped-optimal LQR: a full-state *oracle* reference for what semi-active damping can reach.

Not a realisable controller: it reads the whole vehicle state (``info["state"]``, absolute displacements
included) and the road under all four wheels (``info["road"]``). It is in the evaluation to show where the
targets lie relative to a near-optimal semi-active controller with perfect information.

Design (continuous time, python-control style: a pure function returning the gain). The plant is the
passive 7-DOF car (paper dampers) with an extra force ``f`` per corner (``Dᵀ f``, as in the env), the road
under each wheel a state ``q' = −ε q + w`` (white road velocity — the ISO 8608 waviness 2 — with a slow leak
ε so that the Riccati equation has a stabilising solution), and the ISO 2631-1 Wk filter (analog, without
the 100 Hz low-pass) driven by the heave acceleration. Cost::

    J = ∫ r_wk² w² + r_pitch² θ''² + r_roll² φ''² + r_tire² Σ (k_t δ_t / F_static)² + r_travel² Σ δ_s² + ρ |f|²

solved by :func:`scipy.linalg.solve_continuous_are` with the cross term. Semi-active clipping: the damper
must produce ``f`` on top of the passive damper, ``−(c − c_p) v_rel = f``, so ``c = clip(c_p − f / v_rel,
c_min, c_max)`` — the classic clipped-optimal law. Weights: a grid search on training seeds 0–3 (B and C at
60 km/h) for the lowest Wk RMS heave with tire load below passive.

The controller applies the gain in relative coordinates — tire deflection ``δ_t = z_w − q``, suspension
deflection ``δ_s = T z_b − z_w``, velocities, road, Wk state — the same law (the car's dynamics depend only on
relative positions; the road's own column is ≈ 0 but for the leak), so that single groups of information
can be withheld (``drop``) to see what the oracle's performance rests on (:func:`information_ablation`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal

from road_env.vehicle import build_model, state_space

from ...comfort import wk_state_space
from .controllers import C_MAX, C_MIN, Controller, damping_to_action, divide_by_velocity

__all__ = [
    "DEFAULT_LQR_WEIGHTS",
    "FEEDBACK_GROUPS",
    "ClippedLQRController",
    "information_ablation",
    "lqr_gain",
]

#: Cost weights of :func:`lqr_gain` (see the module docstring; grid search on training seeds 0–3).
DEFAULT_LQR_WEIGHTS: dict[str, float] = {
    "wk": 1.0,
    "pitch": 0.3,
    "roll": 0.3,
    "tire": 3.0,
    "travel": 10.0,
    "force": 1e-8,
}
_ROAD_LEAK = 0.05  # ε [1/s]
#: Columns of the relative-coordinate gain: name → slice of ``[δ_t(4), δ_s(4), ż(7), q(4), x_wk]``.
FEEDBACK_GROUPS: dict[str, slice] = {
    "tire_defl": slice(0, 4),
    "susp_defl": slice(4, 8),
    "velocity": slice(8, 15),
    "road": slice(15, 19),
    "wk_state": slice(19, None),
}


def lqr_gain(weights: dict[str, float] | None = None) -> np.ndarray:
    """Gain ``K`` (4 × (14 + 4 + n_wk)) of ``f = −K [x; q; x_wk]`` for the full car (module docstring)."""
    w = {**DEFAULT_LQR_WEIGHTS, **(weights or {})}
    unknown = set(w) - set(DEFAULT_LQR_WEIGHTS)
    if unknown:
        raise ValueError(f"unknown LQR weights {sorted(unknown)}; valid: {sorted(DEFAULT_LQR_WEIGHTS)}")
    m = build_model("full")
    corners = m.corner_names
    ch = ["heave_acc", "pitch_acc", "roll_acc"]
    ch += [f"tire_defl_{c}" for c in corners] + [f"susp_defl_{c}" for c in corners]
    ss = state_space(m, ch)
    n, nc = ss.A.shape[0], len(corners)
    aw, bw, cw, dw = wk_state_space()
    nw = aw.shape[0]
    cy, dy = np.hstack([ss.C, ss.Dq]), ss.Df  # outputs of [x; q] and f
    a = np.zeros((n + nc + nw, n + nc + nw))
    a[:n, :n], a[:n, n : n + nc] = ss.A, ss.Bq
    a[n : n + nc, n : n + nc] = -_ROAD_LEAK * np.eye(nc)
    a[n + nc :, : n + nc], a[n + nc :, n + nc :] = bw @ cy[:1], aw
    b = np.vstack([ss.Bf, np.zeros((nc, nc)), bw @ dy[:1]])
    pad = np.zeros((1, nw))
    kt = m.k_tire / m.static_load
    rows_c = [w["wk"] * np.hstack([dw[0, 0] * cy[:1], cw])]
    rows_d = [w["wk"] * dw[0, 0] * dy[:1]]
    for i, key in ((1, "pitch"), (2, "roll")):
        rows_c.append(w[key] * np.hstack([cy[i : i + 1], pad]))
        rows_d.append(w[key] * dy[i : i + 1])
    for j in range(nc):
        rows_c.append(w["tire"] * kt[j] * np.hstack([cy[3 + j : 4 + j], pad]))
        rows_d.append(w["tire"] * kt[j] * dy[3 + j : 4 + j])
        rows_c.append(w["travel"] * np.hstack([cy[3 + nc + j : 4 + nc + j], pad]))
        rows_d.append(w["travel"] * dy[3 + nc + j : 4 + nc + j])
    cz, dz = np.vstack(rows_c), np.vstack(rows_d)
    q, s, r = cz.T @ cz, cz.T @ dz, dz.T @ dz + w["force"] * np.eye(nc)
    p = scipy.linalg.solve_continuous_are(a, b, q, r, s=s)
    return np.linalg.solve(r, b.T @ p + s.T)


def _relative_gain(k: np.ndarray) -> np.ndarray:
    """``K`` on ``[z_w, z_b, ż, q, x_wk]`` → the same law on ``[δ_t, δ_s, ż, q, x_wk]`` (module docstring)."""
    t = build_model("full").T  # (4, 3) body → corners; δ_s has 3 independent combinations, hence pinv
    t_pinv = np.linalg.pinv(t)
    n = k.shape[1]  # 14 + 4 + n_wk; the relative vector has one more entry (4 δ_s for 3 body DOFs)
    m = np.zeros((n, n + 1))  # full = m @ relative
    m[0:4, 0:4] = m[0:4, 15:19] = np.eye(4)  # z_w = δ_t + q
    m[4:7, 0:4] = m[4:7, 4:8] = m[4:7, 15:19] = t_pinv  # z_b = T⁺ (δ_s + z_w)
    m[7:14, 8:15] = np.eye(7)
    m[14:18, 15:19] = np.eye(4)
    m[18:, 19:] = np.eye(n - 18)
    return k @ m


@dataclass
class ClippedLQRController(Controller):
    """Clipped-optimal LQR from the true state and road (oracle; see the module docstring).

    ``act(obs, info)`` reads ``info["state"]``, ``info["road"]`` and the heave acceleration ``obs[0]`` (the
    task observation's first channel, scale 1) to run the Wk filter; ``reset()`` clears that filter.
    ``drop``: names of :data:`FEEDBACK_GROUPS` whose feedback is withheld (their gain columns set to 0).
    """

    weights: dict[str, float] = field(default_factory=dict)
    drop: tuple[str, ...] = ()
    dt: float = 0.01

    def __post_init__(self) -> None:
        super().__post_init__()
        bad = set(self.drop) - set(FEEDBACK_GROUPS)
        if bad:
            raise ValueError(f"unknown feedback groups {sorted(bad)}; valid: {list(FEEDBACK_GROUPS)}")
        self.K = _relative_gain(lqr_gain(self.weights))
        for name in self.drop:
            self.K[:, FEEDBACK_GROUPS[name]] = 0.0
        aw, bw, _, _ = wk_state_space()
        # the Wk filter state follows the measured heave acceleration, held over each step (ZOH)
        self._ad = scipy.linalg.expm(aw * self.dt)
        self._bd = np.linalg.solve(aw, (self._ad - np.eye(len(aw))) @ bw)[:, 0]
        self._xw = np.zeros(len(aw))

    def reset(self) -> None:
        self._xw = np.zeros_like(self._xw)

    def damping(self, state: np.ndarray, road: np.ndarray | None = None) -> np.ndarray:
        if road is None:
            raise ValueError("the LQR oracle needs the road under each wheel (info['road'])")
        x = np.asarray(state, dtype=np.float64)
        q = np.asarray(road, dtype=np.float64)
        z, zd = self.model.split_state(x)
        n_c = self.model.n_corners
        z_w, z_b = z[:n_c], z[n_c:]
        rel = np.concatenate([z_w - q, self.T @ z_b - z_w, zd, q, self._xw])
        f = -self.K @ rel
        _, _, v_rel = self.velocities(x)
        return np.clip(self.c_passive - divide_by_velocity(f, v_rel), C_MIN, C_MAX)

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        self._xw = self._ad @ self._xw + self._bd * float(np.asarray(obs)[0])
        return damping_to_action(self.damping(info["state"], info["road"]))


ABLATIONS: dict[str, tuple[str, ...]] = {
    "oracle (all)": (),
    "no road column": ("road",),
    "no tire deflection": ("tire_defl",),
    "no Wk state": ("wk_state",),
    "no tire deflection, no road": ("tire_defl", "road"),
}


def information_ablation(
    seeds: tuple[int, ...] = (5000, 5001, 5002),
    classes: tuple[str, ...] = ("B", "C"),
    speed_kmh: float = 60.0,
) -> list[dict[str, Any]]:
    """Wk RMS heave and tire load of the oracle with single feedback groups withheld (:data:`ABLATIONS`),
    next to passive and skyhook, mean over ``seeds`` per class. Default seeds: the validation seeds."""
    from ...rollout import run_episode
    from .controllers import make_controller
    from .env import make_task_env

    rows = []
    actors = {"passive": make_controller("passive"), "skyhook": make_controller("skyhook")}
    actors |= {f"lqr {k}": ClippedLQRController(drop=v) for k, v in ABLATIONS.items()}
    for name, actor in actors.items():
        row: dict[str, Any] = {"controller": name}
        for cls in classes:
            env = make_task_env("none", road_class=cls, speed_kmh=speed_kmh)
            ms = [run_episode(actor, env, s) for s in seeds]
            row[f"wk_{cls}"] = float(np.mean([m["wk_rms_heave"] for m in ms]))
            row[f"tire_{cls}"] = float(np.mean([m["rel_dyn_tire_load"] for m in ms]))
        rows.append(row)
    return rows


if __name__ == "__main__":  # python -m agents.tasks.semi_active.lqr: the information ablation as a table
    from road_env.cli import format_table

    print(format_table(information_ablation()))
