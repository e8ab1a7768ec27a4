"""LQG on the sensors: the deployable active controller without preview.

A steady-state Kalman filter estimates the car's state and the road under the four wheels from the task
sensors (:data:`agents.observation.SENSORS`: IMU, corner body velocities, suspension velocities and travel) and the
known commands; the road-now LQ gain of :func:`agents.tasks.active_preview.lq_preview.preview_lq_gain` (``h_front = h_rear =
0``) acts on the estimate (certainty equivalence). Nothing here reads ``info["state"]`` or ``info["road"]``.

Filter model: the plant's exact step (``x⁺ = Ad x + B0 q + B1 q⁺ + Bfd u``) with each wheel road a random walk
(``q⁺ = (1 − ε) q + w``, the ISO 8608 w = 2 road's white road velocity: ``var w = 2π² n0² Gd(n0)·v·dt``, class B
``Gd``; left and right treated as independent), a small process noise on the car's accelerations (1 % of the road
drive) and measurement noise of :data:`SENSOR_NOISE_FRACTION` of each channel's passive RMS (the env's sensors
are noise-free; the noise floor keeps the filter well conditioned). The class only scales the road noise, and a
linear filter's gain depends only on noise ratios, so one filter fits every class.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal

from road_env.road import N0, gd_n0
from road_env.spectral import channel_rms

from ...comfort import wk_state_space
from .lq_preview import preview_lq_gain

__all__ = ["SENSOR_NOISE_FRACTION", "LQGController"]

#: Measurement noise of the filter model, as a fraction of each channel's passive RMS.
SENSOR_NOISE_FRACTION = 0.02
_LEAK_PER_S = 0.05


@dataclass
class LQGController:
    """Kalman filter + road-now LQ gain on the sensors (module docstring); ``act(obs, info)`` → env action."""

    env: Any
    max_force_n: float = 2500.0
    weights: dict[str, float] | None = None

    def __post_init__(self) -> None:
        self.plant = p = self.env.unwrapped.plant
        self._filters: dict[float, tuple[np.ndarray, ...]] = {}
        self.K = preview_lq_gain(p, 0, 0, self.weights)
        aw, bw, cw, dw = wk_state_space()
        self._awd, self._bwd, *_ = scipy.signal.cont2discrete((aw, bw, cw, dw), p.dt, method="zoh")
        self.reset()

    def _filter(self, speed: float) -> tuple[np.ndarray, ...]:
        key = round(speed, 9)
        if key in self._filters:
            return self._filters[key]
        p = self.plant
        d, nx, nc, dt = p.dss, p.n_x, p.n_c, p.dt
        leak = 1.0 - _LEAK_PER_S * dt
        A = np.block([[d.Ad, d.B0 + leak * d.B1], [np.zeros((nc, nx)), leak * np.eye(nc)]])
        B = np.vstack([d.Bfd, np.zeros((nc, nc))])
        sens = list(range(p.n_obs))
        C = np.hstack([p.C[sens], p.Dq[sens]])
        var_w = 2 * np.pi**2 * N0**2 * gd_n0("B") * speed * dt
        Qn = np.zeros((nx + nc, nx + nc))
        Qn[nx:, nx:] = var_w * np.eye(nc)
        drive = d.B1 @ (np.sqrt(var_w) * np.eye(nc))
        Qn[:nx, :nx] = 1e-4 * drive @ drive.T + 1e-16 * np.eye(nx)
        rms = channel_rms(p.model, p.sensors, gd_n0("B"), np.array([speed]), p.band)[0]
        Rn = np.diag((SENSOR_NOISE_FRACTION * rms) ** 2)
        P = scipy.linalg.solve_discrete_are(A.T, C.T, Qn, Rn)
        L = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn)
        self._filters[key] = (A, B, C, L)
        return self._filters[key]

    def reset(self) -> None:
        p = self.plant
        self._s = np.zeros(p.n_x + p.n_c)  # predicted [x; q]
        self._u = np.zeros(p.n_c)
        self._xw = np.zeros(self._awd.shape[0])
        self._started = False

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        A, B, C, L = self._filter(float(info["speed"]))
        y = np.asarray(info.get("raw_obs", obs), float)[: self.plant.n_obs]
        if self._started:
            self._s = A @ self._s + B @ self._u
        self._started = True
        s = self._s + L @ (y - C @ self._s)  # the filtered estimate at this sample
        self._s = s
        q = s[self.plant.n_x :]
        u = -self.K @ np.concatenate([s[: self.plant.n_x], q, self._xw])
        self._xw = self._awd @ self._xw + self._bwd[:, 0] * y[0]
        f = np.clip(u, -self.max_force_n, self.max_force_n)
        self._u = f
        return (f / self.plant.max_force).astype(np.float32)
