"""Streaming form of :class:`~estimators.models.wiener_bank.WienerBankEstimator`: one
:class:`~estimators.streaming.fir.FIRStepper` per filter and the running-RMS recursion of the blend."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from estimators.models.running import RMS_FLOOR, blend_weights

from .protocol import check_step_input, mask_index

__all__ = ["BankStepper"]


class BankStepper:
    """Blend of FIR steppers with hat weights on the running log RMS of column ``col``."""

    def __init__(self, firs: Sequence[Any], centers: np.ndarray, col: int, a: float) -> None:
        self._firs = list(firs)
        self.n_envs, self.n_sensors = self._firs[0].n_envs, self._firs[0].n_sensors
        self.lag_steps = self._firs[0].lag_steps
        self._centers, self._col, self._a = np.asarray(centers, float), int(col), float(a)
        self._m = np.zeros(self.n_envs)
        self._count = np.zeros(self.n_envs)
        self._last = np.full(self.n_envs, np.nan)

    def reset(self, mask: np.ndarray | None = None) -> None:
        i = mask_index(mask, self.n_envs)
        for f in self._firs:
            f.reset(mask)
        self._m[i] = 0.0
        self._count[i] = 0.0

    def _blend(self, u: np.ndarray, ws: list[np.ndarray], rows: Any) -> np.ndarray:
        a, x = self._a, u[:, self._col]
        m = (1.0 - a) * (x * x) + a * self._m[rows]
        c = self._count[rows] + 1.0
        self._m[rows], self._count[rows] = m, c
        wts = blend_weights(np.log(np.sqrt(m / (1.0 - a**c)) + RMS_FLOOR), self._centers)
        return sum(wts[:, b] * w for b, w in enumerate(ws))

    def step(self, u_k: np.ndarray) -> np.ndarray:
        u = check_step_input(u_k, self.n_envs, self.n_sensors)
        self._last = self._blend(u, [f.step(u) for f in self._firs], slice(None))
        return self._last.copy()

    def step_reset(self, u_k: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """New episodes in the ``mask`` environments (as :meth:`FIRStepper.step_reset`)."""
        u = check_step_input(u_k, self.n_envs, self.n_sensors)
        m = np.asarray(mask_index(mask, self.n_envs))
        self.reset(m)
        ws = [f.step_reset(u, m) for f in self._firs]
        rows = np.flatnonzero(m)
        self._last[rows] = self._blend(u[rows], [w[rows] for w in ws], rows)
        return self._last.copy()
