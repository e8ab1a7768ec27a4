"""Gain-scheduled linear baseline: a bank of long-window linear filters blended by the running RMS of the
accelerations.

A linear filter cannot adapt to the road's amplitude, and on the nonlinear car the best linear filter differs
between a smooth and a rough road (the dampers' digressive curve, bump stops). This bank fits one
:class:`~estimators.models.wiener.WienerEstimator` per amplitude bin (training records split at the quantiles
of their log RMS heave acceleration) and, at every sample, blends their estimates with piecewise-linear weights
on the causal running log RMS of the first acceleration channel (exponential mean of the square over
``rms_tau_s``). It is the baseline that tells apart "a neural estimator helps because the car is nonlinear"
from "it helps because it schedules on amplitude".
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from .base import RoadEstimator, check_sensors
from .records import restore_form
from .running import RMS_FLOOR, blend_weights, running_rms
from .wiener import WienerEstimator, linear_part

__all__ = ["WienerBankEstimator"]


class WienerBankEstimator(RoadEstimator):
    """Bank of linear filters scheduled by the running RMS of the accelerations (module docstring).

    Parameters
    ----------
    sensors : tuple of str
        Channel names of the columns of ``u`` (the first non-speed channel schedules the bank).
    lag_s : float
        Estimation lag [s].
    linear : dict or None
        :class:`WienerEstimator` settings of every filter (other than sensors, lag and dt).
    n_bins : int
        Filters in the bank.
    rms_tau_s : float
        Time constant of the running RMS [s].
    dt : float
        Sample interval [s].

    Attributes
    ----------
    filters_ : list of WienerEstimator
    centers_ : ndarray, shape (n_bins,)
        Log RMS of the scheduling channel at which each filter has weight 1.
    """

    _fitted_marker = "filters_"

    def __init__(
        self,
        sensors: tuple[str, ...] = ("heave_acc", "pitch_acc"),
        lag_s: float = 0.0,
        linear: dict[str, Any] | None = None,
        n_bins: int = 3,
        rms_tau_s: float = 5.0,
        dt: float = 0.01,
    ) -> None:
        self.sensors = sensors
        self.lag_s = lag_s
        self.linear = linear
        self.n_bins = n_bins
        self.rms_tau_s = rms_tau_s
        self.dt = dt

    def _validate_params(self) -> None:
        check_sensors(self.sensors, allow_none=False)
        if not isinstance(self.n_bins, (int, np.integer)) or self.n_bins < 1:
            raise ValueError(f"n_bins must be an integer >= 1, got {self.n_bins!r}")
        if not (np.isfinite(self.rms_tau_s) and self.rms_tau_s > 0):
            raise ValueError(f"rms_tau_s must be a finite number > 0 [s], got {self.rms_tau_s!r}")
        self.make_linear()._layout()

    def make_linear(self) -> WienerEstimator:
        """An unfitted filter of the bank."""
        return linear_part(self.sensors, self.lag_s, self.dt, self.linear)

    @property
    def _col(self) -> int:
        return next(i for i, s in enumerate(self.sensors) if s != "speed")

    @property
    def _a(self) -> float:
        return float(np.exp(-float(self.dt) / float(self.rms_tau_s)))

    def fit(self, u: Any, y: Any, speed: Any = None) -> WienerBankEstimator:
        """Split the records into ``n_bins`` amplitude bins and fit one filter per bin; ``speed`` [m/s] per
        record where there is no ``"speed"`` column. Returns self."""
        self._validate_params()
        us, ys, _ = self._check_fit_data(u, y, len(self.sensors))
        if len(us) < self.n_bins:
            raise ValueError(f"n_bins={self.n_bins} needs at least as many records, got {len(us)}")
        sp = np.broadcast_to(np.asarray(1.0 if speed is None else speed, float).ravel(), (len(us),))
        level = np.array([np.log(np.sqrt(np.mean(r[:, self._col] ** 2)) + RMS_FLOOR) for r in us])
        order = np.argsort(level, kind="stable")
        groups = np.array_split(order, int(self.n_bins))
        self.filters_, centers = [], []
        for g in groups:
            lin = self.make_linear()
            self.filters_.append(
                lin.fit([us[i] for i in g], [ys[i] for i in g], None if speed is None else sp[g])
            )
            centers.append(float(np.median(level[g])))
        self.centers_ = np.maximum.accumulate(np.asarray(centers)) + 1e-9 * np.arange(len(centers))
        self.lag_steps_ = self.filters_[0].lag_steps_
        self.n_features_in_ = len(self.sensors)
        return self

    def predict(self, u: Any) -> np.ndarray | list[np.ndarray]:
        """Front-left road estimate [m] aligned with the input (NaN over the first window and the last lag)."""
        self._check_is_fitted()
        us, form = self._check_inputs(u, len(self.sensors))
        return restore_form([self.predict_batch(rec[None])[0] for rec in us], form)

    def predict_batch(self, u: np.ndarray) -> np.ndarray:
        """:meth:`predict` for equal-length records ``(n_records, T, n_sensors)``."""
        self._check_is_fitted()
        us, form = self._check_inputs(u, len(self.sensors))
        if form == "list":
            raise ValueError(
                "predict_batch needs equal-length records as one (n_records, T, n_sensors) array"
            )
        u = np.stack(us)
        est = self.stream_batch(u)
        T, L, W = u.shape[1], self.lag_steps_, self.filters_[0].n_taps_
        out = np.full((u.shape[0], T), np.nan)
        out[:, : T - L] = est[:, L:]
        out[:, : max(0, W - 1 - L)] = np.nan
        return out

    def stream_batch(self, u: np.ndarray) -> np.ndarray:
        """The blended estimate at every input sample ``k`` (of the road at ``k − L``), zero input before the
        record (as the stepper): ``u`` (n, T, n_sensors) -> (n, T)."""
        wts = blend_weights(np.log(running_rms(u[:, :, self._col], self._a)), self.centers_)
        return sum(wts[..., b] * f.stream_batch(u) for b, f in enumerate(self.filters_))

    def stepper(self, n_envs: int = 1) -> Any:
        """The bank step by step (:class:`~estimators.streaming.bank.BankStepper`)."""
        from estimators.streaming.bank import BankStepper

        self._check_is_fitted()
        return BankStepper([f.stepper(n_envs) for f in self.filters_], self.centers_, self._col, self._a)

    def _get_state(self) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
        meta = {"n_train_samples": [float(f.n_train_samples_) for f in self.filters_]}
        tensors = {f"coef{b}": torch.from_numpy(f.coef_) for b, f in enumerate(self.filters_)}
        return meta, {**tensors, "centers": torch.from_numpy(self.centers_)}

    def _set_state(self, meta: dict[str, Any], tensors: dict[str, torch.Tensor]) -> None:
        self.filters_ = []
        for b in range(int(self.n_bins)):
            lin = self.make_linear()
            lin._set_state(
                {"n_inputs": len(self.sensors), "n_train_samples": meta["n_train_samples"][b]},
                {"coef": tensors[f"coef{b}"]},
            )
            lin.lag_steps_ = lin._layout().lag
            self.filters_.append(lin)
        self.centers_ = self._check_shape(
            "centers", tensors["centers"].numpy().astype(float), (int(self.n_bins),)
        )
        self.n_features_in_ = len(self.sensors)
