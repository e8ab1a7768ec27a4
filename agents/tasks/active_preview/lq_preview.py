"""Discrete LQ control of the active full car with road preview: the oracle references of the active task.

Design (discrete time, the environment's own exact step, so the gain is optimal for the plant it drives). The
state is the car with its actuator lag (``[z; ż; f]``, :mod:`road_env.envs.plant`), the road registers and the
ISO 2631-1 Wk filter (analog, 100 Hz low-pass omitted, sampled with a zero-order hold) driven by the heave
acceleration:

* **front register** ``F_j`` (j = 0 … h_f), per track: the road the front wheel meets at step ``k + j``
  (``h_f = 0``: only the road under it now; ``h_f > 0``: a look-ahead sensor, an upper bound);
* **rear register** ``R_i`` (i = 0 … H), per track: the road the rear wheel meets at step ``k + i``. A lag-0
  estimate of the front road gives ``H = ⌊L/(v·dt)⌋`` (the wheelbase preview); an estimator lag ``λ`` leaves
  ``⌊(L/v − λ)/dt⌋``; ``H = 0`` is "road now only".

Each register shifts by one step per step; its newest entry is held (a random walk, whose best prediction is
its last value: certainty equivalence), with a slow leak ``ε = 0.05 /s`` so the Riccati equation has a
stabilising solution. The wheel roads over a step enter the exact first-order-hold step ``B0 q_k + B1 q_{k+1}``
with ``q_{k+1}`` the register's next entry. Cost per step::

    J = Σ w_wk² wk² + w_pitch² θ''² + w_roll² φ''² + w_tire² Σ (F_t/F_static)² + w_travel² Σ (δ_s/0.1 m)² + ρ |u|²

solved by :func:`scipy.linalg.solve_discrete_are` with the cross term. Tire load and travel weights are set so
that both stay at or below the passive car's (:data:`DEFAULT_WEIGHTS`, a grid on training seeds; see
``docs/active_preview.md``).

:class:`PreviewLQController` applies the gain. It reads the true state and the road under the four wheels now
(``info``: an oracle), and the *future* rear road from the preview buffer of the observation
(:mod:`estimators.streaming.preview`) as increments over the buffer's value at the rear axle, added to the true
rear road now: ``R_i = q_rear + b(d_i) − b(L)``, ``d_i = L − i·v·dt`` behind the front axle. Fed the true-road
buffer it is the preview oracle; fed the estimate it is "the oracle fed the estimate" (the estimate's slow error
cancels in the increment). With ``source="episode"`` it reads the registers from the episode's road itself
(look-ahead rows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal

from road_env.envs.config import TRAVEL_REF
from road_env.envs.plant import Plant

from ...comfort import wk_state_space

__all__ = ["DEFAULT_WEIGHTS", "PreviewLQController", "preview_lq_gain", "rear_horizon_steps"]

#: Cost weights (module docstring); ``force`` is ρ [1/N²].
DEFAULT_WEIGHTS: dict[str, float] = {
    "wk": 1.0,
    "pitch": 0.4,
    "roll": 0.63,
    "tire": 3.0,
    "travel": 1.0,
    "force": 1e-8,
}
_LEAK_PER_S = 0.05


def rear_horizon_steps(wheelbase_m: float, speed: float, dt: float, lag_s: float = 0.0) -> int:
    """Steps of rear-road preview a front-road source of lag ``lag_s`` [s] leaves: ⌊(L/v − λ)/dt⌋ (≥ 0)."""
    return max(0, math.floor((wheelbase_m / speed - lag_s) / dt + 1e-9))


def _register(n: int, leak: float) -> tuple[np.ndarray, np.ndarray]:
    """Shift matrix (n × n) of a register whose entry i holds the road at step k + i, and the next-entry map."""
    a = np.zeros((n, n))
    a[np.arange(n - 1), np.arange(1, n)] = 1.0
    a[n - 1, n - 1] = leak
    return a, a[:1]


def preview_lq_gain(
    plant: Plant, h_front: int, h_rear: int, weights: dict[str, float] | None = None
) -> np.ndarray:
    """Gain ``K`` (4 × n_s) of ``u = −K s``, ``s = [x; F_L; F_R; R_L; R_R; x_wk]`` (module docstring).

    ``plant``: the full car's active :class:`~road_env.envs.plant.Plant` (its dt and actuator lag);
    ``h_front``, ``h_rear`` >= 0: the front and rear preview steps.
    """
    w = {**DEFAULT_WEIGHTS, **(weights or {})}
    unknown = set(w) - set(DEFAULT_WEIGHTS)
    if unknown:
        raise ValueError(f"unknown LQ weights {sorted(unknown)}; valid: {sorted(DEFAULT_WEIGHTS)}")
    if plant.config.model != "full" or plant.control != "active":
        raise ValueError("preview_lq_gain needs the full car with control='active'")
    if h_front < 0 or h_rear < 0:
        raise ValueError(f"preview steps must be >= 0, got h_front={h_front}, h_rear={h_rear}")
    dt, d, nx, nc = plant.dt, plant.dss, plant.n_x, plant.n_c
    leak = 1.0 - _LEAK_PER_S * dt
    nf, nr = h_front + 1, h_rear + 1
    n_r = 2 * (nf + nr)
    a_r = np.zeros((n_r, n_r))
    s0 = np.zeros((4, n_r))  # wheel roads now (LF RF LR RR) from the registers
    s1 = np.zeros((4, n_r))  # ... and at the next step
    offsets = [0, nf, 2 * nf, 2 * nf + nr]
    for wheel, (o, n) in enumerate(zip(offsets, (nf, nf, nr, nr), strict=True)):
        shift, nxt = _register(n, leak)
        a_r[o : o + n, o : o + n] = shift
        s0[wheel, o] = 1.0
        s1[wheel, o : o + n] = nxt[0]
    rows = np.arange(
        plant.n_obs, plant.n_out
    )  # reward channels: heave, pitch, roll, tire forces, deflections
    cy = plant.C[rows]
    dy = plant.Dq[rows] @ s0 + plant.Dqd[rows] @ (s1 - s0) / dt
    dyu = plant.Df[rows]
    aw, bw, cw, dw = wk_state_space()
    awd, bwd, *_ = scipy.signal.cont2discrete((aw, bw, cw, dw), dt, method="zoh")
    nw = aw.shape[0]
    n_s = nx + n_r + nw
    A = np.zeros((n_s, n_s))
    B = np.zeros((n_s, nc))
    A[:nx, :nx] = d.Ad
    A[:nx, nx : nx + n_r] = d.B0 @ s0 + d.B1 @ s1
    B[:nx] = d.Bfd
    A[nx : nx + n_r, nx : nx + n_r] = a_r
    A[nx + n_r :, :nx] = bwd @ cy[:1]
    A[nx + n_r :, nx : nx + n_r] = bwd @ dy[:1]
    A[nx + n_r :, nx + n_r :] = awd
    B[nx + n_r :] = bwd @ dyu[:1]
    y_s = np.hstack([cy, dy, np.zeros((cy.shape[0], nw))])  # reward channels from the state
    load = plant.model.static_load
    scale = np.concatenate(
        [[1.0, w["pitch"], w["roll"]], w["tire"] / load, np.full(nc, w["travel"] / TRAVEL_REF)]
    )
    cz = scale[:, None] * y_s
    dz = scale[:, None] * dyu
    cz[0] = w["wk"] * (dw[0, 0] * y_s[0] + np.concatenate([np.zeros(nx + n_r), cw[0]]))
    dz[0] = w["wk"] * dw[0, 0] * dyu[0]
    Q, S, R = cz.T @ cz, cz.T @ dz, dz.T @ dz + w["force"] * np.eye(nc)
    P = scipy.linalg.solve_discrete_are(A, B, Q, R, s=S)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)


@dataclass
class PreviewLQController:
    """The preview LQ law on an active task env (module docstring); ``act(obs, info)`` → the env action.

    Parameters
    ----------
    env: the task env (:func:`agents.tasks.active_preview.env.make_active_env`), whose plant fixes dt, lag and force scale.
    h_front: look-ahead steps of the front road (``source="episode"`` only).
    preview: ``"none"`` (road now only), ``"buffer"`` (rear preview from the observation's preview buffer)
        or ``"episode"`` (both registers from the episode's true road).
    source_lag_s: the lag of the buffer's source [s] (it shortens the rear horizon).
    max_force_n: actuator limit [N] (the command is clipped there).
    """

    env: Any
    preview: str = "none"
    h_front: int = 0
    source_lag_s: float = 0.0
    max_force_n: float = 2500.0
    weights: dict[str, float] | None = None

    def __post_init__(self) -> None:
        if self.preview not in ("none", "buffer", "episode"):
            raise ValueError(f"preview must be 'none', 'buffer' or 'episode', got {self.preview!r}")
        base = self.env.unwrapped
        self.plant: Plant = base.plant
        self._gains: dict[float, tuple[np.ndarray, int]] = {}
        aw, bw, cw, dw = wk_state_space()
        self._awd, self._bwd, *_ = scipy.signal.cont2discrete((aw, bw, cw, dw), self.plant.dt, method="zoh")
        self._xw = np.zeros(aw.shape[0])
        self._k = 0

    def gain(self, speed: float) -> tuple[np.ndarray, int]:
        """The gain for an episode speed [m/s] and its rear horizon (cached per speed)."""
        key = round(speed, 9)
        if key not in self._gains:
            L, dt = self.plant.model.wheelbase, self.plant.dt
            if self.preview == "none":
                h_rear = 0
            elif self.preview == "episode":
                h_rear = rear_horizon_steps(L, speed, dt) + self.h_front
            else:
                h_rear = rear_horizon_steps(L, speed, dt, self.source_lag_s)
            hf = self.h_front if self.preview == "episode" else 0
            self._gains[key] = (preview_lq_gain(self.plant, hf, h_rear, self.weights), h_rear)
        return self._gains[key]

    def reset(self) -> None:
        self._xw[:] = 0.0
        self._k = 0

    def registers(self, obs: np.ndarray, info: dict[str, Any], h_rear: int) -> np.ndarray:
        """``[F_L; F_R; R_L; R_R]`` for this step (module docstring)."""
        road = np.asarray(info["road"], float)
        speed, dt, L = float(info["speed"]), self.plant.dt, self.plant.model.wheelbase
        hf = self.h_front if self.preview == "episode" else 0
        if self.preview == "episode":
            q = self.env.unwrapped.episode.q
            k = self._k
            idx_f = np.minimum(k + np.arange(hf + 1), q.shape[0] - 1)
            idx_r = np.minimum(k + np.arange(h_rear + 1), q.shape[0] - 1)
            return np.concatenate([q[idx_f, 0], q[idx_f, 1], q[idx_r, 2], q[idx_r, 3]])
        rear_l = np.full(h_rear + 1, road[2])
        rear_r = np.full(h_rear + 1, road[3])
        if h_rear > 0:
            n = (obs.shape[0] - len(self.plant.sensors) - 2) // 2
            base = len(self.plant.sensors)
            lag = float(obs[base + 2 * n])
            pts = speed * lag + L * (np.arange(n) / (n - 1))  # distance behind the front axle, newest first
            d = L - speed * dt * np.arange(h_rear + 1)
            for track, rear in ((0, rear_l), (1, rear_r)):
                b = np.asarray(obs[base + track * n : base + (track + 1) * n], float)[::-1]
                vals = np.interp(d, pts, b)
                rear += vals - vals[0]
        return np.concatenate([np.full(hf + 1, road[0]), np.full(hf + 1, road[1]), rear_l, rear_r])

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        obs = np.asarray(obs, float)
        K, h_rear = self.gain(float(info["speed"]))
        s = np.concatenate([np.asarray(info["state"], float), self.registers(obs, info, h_rear), self._xw])
        u = -K @ s
        # the Wk filter follows the measured heave acceleration (the first sensor), as in the design
        heave = float(np.asarray(info.get("raw_obs", obs))[0])
        self._xw = self._awd @ self._xw + self._bwd[:, 0] * heave
        self._k += 1
        f = np.clip(u, -self.max_force_n, self.max_force_n)
        return (f / self.plant.max_force).astype(np.float32)
