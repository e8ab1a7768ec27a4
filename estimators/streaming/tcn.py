"""Streaming form of :class:`~estimators.models.neural_residual.NeuralResidualEstimator`: the linear part's
:class:`~estimators.streaming.fir.FIRStepper`, the running RMS recursions and the causal TCN step by step.

Each dilated layer keeps a ring of its input over its span ``(K − 1)·d + 1`` samples (zero history after a
reset: the causal zero padding of ``predict``), so one step is one small product per layer — the same sums as
``torch.nn.Conv1d`` over the whole record, in float64.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from estimators.models.running import FEATURE_CLIP, RMS_FLOOR, SHAPE_TAU_FACTOR
from estimators.models.wiener import SPEED_CENTER, SPEED_HALF_RANGE

from .protocol import check_step_input, mask_index

__all__ = ["ResidualStepper"]


class ResidualStepper:
    """Step-by-step :class:`~estimators.models.neural_residual.NeuralResidualEstimator` for ``n_envs``
    environments; ``step(u_k)`` returns the estimate of the road ``lag_steps`` samples before ``u_k``."""

    def __init__(self, est: Any, n_envs: int = 1) -> None:
        self._eps, self._clip = RMS_FLOOR, FEATURE_CLIP

        self.n_envs, self.n_sensors = int(n_envs), len(est.sensors)
        self.lag_steps = int(est.lag_steps_)
        self._fir = est.linear_.stepper(self.n_envs)
        self._acc = np.asarray(est._acc_cols)
        self._speed = est._speed_col
        self._s0, self._s1 = SPEED_CENTER, SPEED_HALF_RANGE
        self._a = float(np.exp(-float(est.dt) / float(est.rms_tau_s)))
        self._b = float(np.exp(-float(est.dt) / (SHAPE_TAU_FACTOR * float(est.rms_tau_s))))
        self._center = np.asarray(est.log_center_, float)
        sd = {k: v.detach().numpy().astype(np.float64) for k, v in est.net_.state_dict().items()}
        self._wi, self._bi = sd["inp.weight"][:, :, 0], sd["inp.bias"]
        K = int(est.kernel_size)
        self._layers = []
        for i, d in enumerate(est.net_.dilations):
            w = sd[f"convs.{i}.weight"]  # (C, C, K): tap j multiplies the input (K - 1 - j)·d samples back
            span = (K - 1) * d + 1
            back = np.array([(K - 1 - j) * d for j in range(K)])
            self._layers.append((w.reshape(w.shape[0], -1).T.copy(), sd[f"convs.{i}.bias"], span, back))
        self._wo, self._bo = sd["out.weight"][0, :, 0], float(sd["out.bias"][0])
        C = self._wi.shape[0]
        self._bufs = [np.zeros((self.n_envs, C, span)) for _, _, span, _ in self._layers]
        self._pos = [0] * len(self._layers)
        n_sig = len(self._acc) + 1
        self._m = np.zeros((self.n_envs, n_sig))
        self._m3 = np.zeros((self.n_envs, n_sig - 1))
        self._m4 = np.zeros((self.n_envs, n_sig - 1))
        self._count = np.zeros(self.n_envs)
        self._last = np.full(self.n_envs, np.nan)

    def reset(self, mask: np.ndarray | None = None) -> None:
        i = mask_index(mask, self.n_envs)
        self._fir.reset(mask)
        for b in self._bufs:
            b[i] = 0.0
        self._m[i] = 0.0
        self._m3[i] = 0.0
        self._m4[i] = 0.0
        self._count[i] = 0.0

    def step(self, u_k: np.ndarray) -> np.ndarray:
        u = check_step_input(u_k, self.n_envs, self.n_sensors)
        w = self._fir.step(u)
        self._pos = [(p + 1) % span for p, (_, _, span, _) in zip(self._pos, self._layers, strict=True)]
        self._last = self._advance(u, w, slice(None))
        return self._last.copy()

    def step_reset(self, u_k: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Start new episodes in the ``mask`` environments with sample ``u_k`` while the others do not step
        (as :meth:`FIRStepper.step_reset <estimators.streaming.fir.FIRStepper.step_reset>`); returns the newest
        estimate of every environment (the others' last one)."""
        u = check_step_input(u_k, self.n_envs, self.n_sensors)
        m = np.asarray(mask_index(mask, self.n_envs))
        self.reset(m)
        w = self._fir.step_reset(u, m)
        rows = np.flatnonzero(m)
        self._last[rows] = self._advance(u[rows], w[rows], rows)
        return self._last.copy()

    def _advance(self, u: np.ndarray, w: np.ndarray, rows: Any) -> np.ndarray:
        """Feed the newest sample of the ``rows`` environments (ring positions already moved)."""
        sig = np.concatenate([u[:, self._acc], w[:, None]], axis=1)
        a = self._a
        m = (1.0 - a) * (sig * sig) + a * self._m[rows]
        c = self._count[rows] + 1.0
        self._m[rows], self._count[rows] = m, c
        rms = np.sqrt(m / (1.0 - a ** c[:, None])) + self._eps
        z = np.clip(sig / rms, -self._clip, self._clip)
        za, b = z[:, :-1], self._b
        m3 = (1.0 - b) * za**3 + b * self._m3[rows]
        m4 = (1.0 - b) * za**4 + b * self._m4[rows]
        self._m3[rows], self._m4[rows] = m3, m4
        corr = 1.0 - b ** c[:, None]
        feats = [
            z,
            np.clip(np.log(rms) - self._center, -self._clip, self._clip),
            np.clip(m3 / corr, -self._clip, self._clip),
            np.clip(m4 / corr - 3.0, -self._clip, self._clip),
        ]
        if self._speed is not None:
            feats.append(((u[:, self._speed] - self._s0) / self._s1)[:, None])
        h = np.concatenate(feats, axis=1) @ self._wi.T + self._bi
        for (wt, b, span, back), buf, p in zip(self._layers, self._bufs, self._pos, strict=True):
            buf[rows, :, p] = h
            taps = buf[rows][:, :, (p - back) % span]  # (n, C, K)
            h = h + np.tanh(taps.reshape(taps.shape[0], -1) @ wt + b)
        return w + rms[:, -1] * (h @ self._wo + self._bo)
