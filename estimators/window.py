"""Long-window linear (Wiener / FIR) road estimator with a stated lag, learned from data (P2).

At output position ``p`` (the road under the front-left wheel at sample ``p``) the estimate is a linear
combination of every input channel over the window ``[p − window_s, p + lag_s]``::

    ŷ[p] = Σ_d s(p+L)^d Σ_c Σ_j w[d, c, j] · x_c[p + L − j],   j = 0 … W−1,  W = window/dt + L + 1

with ``s`` the normalised speed ``(v − 65 km/h) / 35 km/h`` when a ``"speed"`` column is among the sensors and
``speed_degree > 0`` (gain scheduling: one model across 30–100 km/h), else ``s^0 = 1`` only.

For a linear vehicle on a Gaussian road the best estimator is linear, so with a long enough window and enough
data this *is* the best causal linear estimator at the lag — the "causal fixed-lag bound" of
:mod:`estimators.causal_bound` is this estimator fitted on one condition. A linear map is scale-equivariant, so
the ×16 amplitude range of road classes A–E needs no input normalisation; records are weighted by the inverse
variance of their (weighted) target so every class counts equally in the fit.

The fit is ridge least squares on the exact windowed rows (the "covariance method"; the FFT "autocorrelation
method" was tried and lost 0.04 in R at lag 0 to its edge bias). The normal equations ``Σ φφᵀ``, ``Σ φy`` are
accumulated record by record, so training scales to hours of driving and can be checkpointed and resumed
(:mod:`estimators.train`). Hand-written (a few lines of NumPy) because the accumulation across records, the
per-record weighting and the speed schedule are what a generic solver lacks. With ``weighting="band"`` (the
default) inputs and target are first high-passed *causally* in distance (2nd-order Butterworth, 30 m), so the
fit minimises the P2 band error of :func:`estimators.metrics.score_record` with ``causal=True``; the estimator
still returns the unfiltered road estimate (a linear filter commutes with the weighting).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.signal
import torch
from numpy.lib.stride_tricks import sliding_window_view

from .base import BaseEstimator, _choice, as_input_records, restore_form
from .io import load_checkpoint, save_checkpoint

__all__ = ["WienerEstimator", "WienerStats", "causal_band_weight"]

WEIGHTINGS = ("band", "band_zero_phase", "full")
SPEED_CENTER = 65.0 / 3.6  # [m/s]
SPEED_HALF_RANGE = 35.0 / 3.6  # [m/s]
_WEIGHT_SETTLE_S = 3.0  # seconds dropped after the causal weighting filter starts from rest


def causal_band_weight(
    x: np.ndarray, speed: float, dt: float, cutoff_wavelength_m: float = 30.0
) -> np.ndarray:
    """Causal 2nd-order Butterworth high-pass in distance of ``x`` (..., T) at constant ``speed`` [m/s]."""
    sos = scipy.signal.butter(2, speed / cutoff_wavelength_m, btype="highpass", fs=1.0 / dt, output="sos")
    return scipy.signal.sosfilt(sos, x, axis=-1)


@dataclass
class WienerStats:
    """Accumulated normal equations of a Wiener fit (everything a checkpoint must hold).

    ``gram`` = Σ wᵣ φφᵀ and ``cross`` = Σ wᵣ φ y over the samples of all records (covariance method: only steps
    whose whole window exists), each record weighted by wᵣ = 1 / var(its weighted target); ``n`` samples and
    ``n_records`` records seen.
    """

    gram: np.ndarray
    cross: np.ndarray
    n: float = 0.0
    n_records: int = 0

    @classmethod
    def empty(cls, n_features: int) -> WienerStats:
        return cls(np.zeros((n_features, n_features)), np.zeros(n_features))

    def tensors(self) -> dict[str, torch.Tensor]:
        return {"gram": torch.from_numpy(self.gram.copy()), "cross": torch.from_numpy(self.cross.copy())}


class WienerEstimator(BaseEstimator):
    """Linear FIR (Wiener) estimator of the front-left road over a long input window, at a stated lag.

    Parameters
    ----------
    sensors
        Channel names of the columns of ``u``. A ``"speed"`` column [m/s] is used for gain scheduling (and for
        the band weighting in ``fit``); the others are filtered.
    lag_s
        Estimation lag [s]: the estimate of the road at sample ``p`` uses inputs up to ``p + lag_s``.
    window_s
        Input history before the estimated sample [s] (the window is ``window_s + lag_s`` long).
    speed_degree
        Degree of the polynomial speed schedule (0: one filter for all speeds; needs a ``"speed"`` sensor if
        > 0).
    weighting
        ``"band"``: minimise the causally 30 m high-passed error (|B|², the P2 band score);
        ``"band_zero_phase"``: the same filter twice (|B|⁴, the P3 zero-phase band score); ``"full"``: raw error.
    ridge
        Relative Tikhonov regularisation (times the mean diagonal of the normal matrix).
    dt
        Sample interval [s].
    cutoff_wavelength_m
        Band-weighting high-pass wavelength [m].
    row_stride
        Use every ``row_stride``-th time step as a least-squares row (adjacent rows are nearly collinear; 2
        halves the fit time at no measurable loss).
    dense_s, block
        Taps over the newest ``dense_s + lag_s`` [s] are free; older taps share one weight per ``block``
        samples (``block=1``: every tap free). Long windows need this to stay cheap.

    Attributes
    ----------
    coef_ : ndarray, shape (speed_degree + 1, n_channels, n_taps_)
        FIR taps per speed power and channel; tap j multiplies the input j samples before ``p + lag``.
    n_taps_, lag_steps_ : int
    n_train_samples_ : float
        Samples the fit saw.
    """

    _fitted_marker = "coef_"

    def __init__(
        self,
        sensors: tuple[str, ...] = ("heave_acc", "pitch_acc"),
        lag_s: float = 0.0,
        window_s: float = 2.0,
        speed_degree: int = 0,
        weighting: str = "band",
        ridge: float = 1e-7,
        dt: float = 0.01,
        cutoff_wavelength_m: float = 30.0,
        row_stride: int = 2,
        dense_s: float = 1.0,
        block: int = 1,
    ) -> None:
        self.sensors = sensors
        self.lag_s = lag_s
        self.window_s = window_s
        self.speed_degree = speed_degree
        self.weighting = weighting
        self.ridge = ridge
        self.dt = dt
        self.cutoff_wavelength_m = cutoff_wavelength_m
        self.row_stride = row_stride
        self.dense_s = dense_s
        self.block = block

    # ------------------------------------------------------------------ settings
    def _layout(self) -> tuple[list[int], int | None, int, int]:
        """Filtered-channel columns, the speed column (or None), taps W and lag steps L."""
        sensors = tuple(self.sensors)
        if not sensors:
            raise ValueError("sensors must name at least one channel")
        if not self.dt > 0:
            raise ValueError(f"dt must be > 0 [s], got {self.dt!r}")
        if not self.lag_s >= 0:
            raise ValueError(f"lag_s must be >= 0 [s], got {self.lag_s!r}")
        if not self.window_s > 0:
            raise ValueError(f"window_s must be > 0 [s], got {self.window_s!r}")
        if not isinstance(self.speed_degree, (int, np.integer)) or self.speed_degree < 0:
            raise ValueError(f"speed_degree must be an integer >= 0, got {self.speed_degree!r}")
        _choice("weighting", self.weighting, WEIGHTINGS)
        cols = [i for i, s in enumerate(sensors) if s != "speed"]
        speed_col = sensors.index("speed") if "speed" in sensors else None
        if not cols:
            raise ValueError("sensors need at least one channel other than 'speed'")
        if self.speed_degree > 0 and speed_col is None:
            raise ValueError(f"speed_degree={self.speed_degree} needs a 'speed' column in sensors {sensors}")
        L = round(self.lag_s / self.dt)
        W = round(self.window_s / self.dt) + L + 1
        return cols, speed_col, W, L

    # ------------------------------------------------------------------ fitting
    def new_stats(self) -> WienerStats:
        """Empty correlation sums for this estimator's layout."""
        cols, _, W, L = self._layout()
        return WienerStats.empty((int(self.speed_degree) + 1) * len(cols) * self._basis(W, L).shape[1])

    def _basis(self, W: int, L: int) -> np.ndarray:
        """Tap basis (W, n_b): one column per tap over the newest ``dense_s + lag_s``, older taps summed in
        blocks of ``block`` samples (a long memory at a fraction of the parameters; 1 = all taps free)."""
        if not isinstance(self.block, (int, np.integer)) or self.block < 1:
            raise ValueError(f"block must be an integer >= 1 [samples], got {self.block!r}")
        n_dense = min(W, round(self.dense_s / self.dt) + L + 1) if self.block > 1 else W
        starts = list(range(n_dense)) + list(range(n_dense, W, int(self.block)))
        P = np.zeros((W, len(starts)))
        for i, a in enumerate(starts):
            P[a : (a + 1 if a < n_dense else min(W, a + int(self.block))), i] = 1.0
        return P

    def accumulate(self, stats: WienerStats, u: Any, y: Any, speed: Any = None) -> WienerStats:
        """Add records to ``stats`` (in place; returned). ``u`` as in :meth:`predict`, ``y`` the road [m];
        ``speed`` [m/s] per record (scalar or one per record) if there is no ``"speed"`` column."""
        cols, speed_col, W, L = self._layout()
        us, _ = as_input_records(u)
        ys = [
            np.asarray(r, float).ravel()
            for r in (y if isinstance(y, (list, tuple)) or np.ndim(y) == 2 else [y])
        ]
        if len(ys) != len(us):
            raise ValueError(f"u has {len(us)} records but y has {len(ys)}")
        speeds = self._record_speeds(us, speed_col, speed)
        deg = int(self.speed_degree)
        P = self._basis(W, L)
        settle = round(_WEIGHT_SETTLE_S / self.dt) if self.weighting != "full" else 0
        for rec, yr, v in zip(us, ys, speeds, strict=True):
            if rec.shape[1] != len(self.sensors):
                raise ValueError(f"u has {rec.shape[1]} columns but sensors are {tuple(self.sensors)}")
            if yr.shape[0] != rec.shape[0]:
                raise ValueError(f"y has {yr.shape[0]} samples but u has {rec.shape[0]}")
            x, t = rec[:, cols].T, yr
            for _ in range({"band": 1, "band_zero_phase": 2, "full": 0}[self.weighting]):
                x = causal_band_weight(x, v, self.dt, self.cutoff_wavelength_m)
                t = causal_band_weight(t, v, self.dt, self.cutoff_wavelength_m)
            x, t = x[:, settle:], t[settle:]
            if x.shape[1] < 2 * W:
                raise ValueError(f"records must be longer than {2 * W * self.dt + settle * self.dt:.1f} s")
            wgt = 1.0 / max(float(np.var(t)), 1e-300)
            s = (v - SPEED_CENTER) / SPEED_HALF_RANGE
            # rows: steps k = W-1 … T-1 (every `row_stride`-th); columns (c, j): x_c[k - j]
            X = np.concatenate([sliding_window_view(xc, W)[:: self.row_stride, ::-1] @ P for xc in x], axis=1)
            tgt = t[W - 1 - L : t.shape[0] - L][:: self.row_stride]
            g0 = X.T @ X
            c0 = X.T @ tgt
            sp = np.power(s, np.arange(deg + 1))
            stats.gram += wgt * np.kron(np.outer(sp, sp), g0)
            stats.cross += wgt * np.kron(sp, c0)
            stats.n += X.shape[0]
            stats.n_records += 1
        return stats

    def fit_stats(self, stats: WienerStats) -> WienerEstimator:
        """Solve the normal equations from accumulated sums; returns self."""
        cols, _, W, L = self._layout()
        if stats.n_records == 0:
            raise ValueError("no records accumulated; nothing to fit")
        deg, n_ch = int(self.speed_degree), len(cols)
        P = self._basis(W, L)
        n_f = (deg + 1) * n_ch * P.shape[1]
        if stats.gram.shape != (n_f, n_f):
            raise ValueError(f"stats have {stats.gram.shape[0]} features, this layout needs {n_f}")
        G = 0.5 * (stats.gram + stats.gram.T)
        b = stats.cross
        lam = float(self.ridge) * float(np.mean(np.diag(G)))
        coef = np.linalg.solve(G + lam * np.eye(n_f), b)
        self.coef_ = coef.reshape(deg + 1, n_ch, P.shape[1]) @ P.T
        self.n_taps_, self.lag_steps_ = W, L
        self.n_train_samples_ = float(stats.n)
        self.n_inputs_ = len(self.sensors)
        return self

    def fit(self, u: Any, y: Any, speed: Any = None) -> WienerEstimator:
        """Fit on records ``u`` (see :meth:`predict`) and front-left road ``y`` [m]; ``speed`` [m/s] per record
        when there is no ``"speed"`` column (needed by the band weighting). Returns self."""
        return self.fit_stats(self.accumulate(self.new_stats(), u, y, speed))

    def _record_speeds(self, us: list[np.ndarray], speed_col: int | None, speed: Any) -> list[float]:
        if speed_col is not None:
            return [float(np.mean(r[:, speed_col])) for r in us]
        if speed is None:
            if self.weighting != "full":
                raise ValueError(
                    f"weighting={self.weighting!r} needs the speed: add a 'speed' sensor or pass speed="
                )
            return [SPEED_CENTER] * len(us)
        sp = (
            np.broadcast_to(np.asarray(speed, float).ravel(), (len(us),))
            if np.size(speed) in (1, len(us))
            else None
        )
        if sp is None or np.any(sp <= 0):
            raise ValueError(f"speed must be > 0 [m/s], scalar or one per record ({len(us)}), got {speed!r}")
        return [float(v) for v in sp]

    # ------------------------------------------------------------------ inference
    def predict(self, u: Any) -> np.ndarray | list[np.ndarray]:
        """Front-left road estimate [m] aligned with the input's time axis: element ``p`` estimates the road at
        sample ``p``; the first ``window_s / dt`` positions (taps missing) and the last ``lag_s / dt`` are NaN.

        ``u``: ``(T, n_sensors)`` SI signals, a list of such records, or ``(n_records, T, n_sensors)``.
        """
        self._check_is_fitted()
        cols, speed_col, W, L = self._layout()
        us, form = as_input_records(u)
        outs = []
        for rec in us:
            if rec.shape[1] != len(self.sensors):
                raise ValueError(
                    f"u has {rec.shape[1]} columns but the estimator was fitted on sensors {tuple(self.sensors)}"
                )
            outs.append(self._predict_batch(rec[None], cols, speed_col, W, L)[0])
        return restore_form(outs, form)

    def predict_batch(self, u: np.ndarray) -> np.ndarray:
        """:meth:`predict` for an array ``(n_records, T, n_sensors)`` in one vectorised pass."""
        self._check_is_fitted()
        cols, speed_col, W, L = self._layout()
        u = np.asarray(u, float)
        if u.ndim != 3 or u.shape[2] != len(self.sensors):
            raise ValueError(f"u must have shape (n_records, T, {len(self.sensors)}), got {u.shape}")
        return self._predict_batch(u, cols, speed_col, W, L)

    def _predict_batch(
        self, u: np.ndarray, cols: list[int], speed_col: int | None, W: int, L: int
    ) -> np.ndarray:
        if not np.isfinite(u).all():
            raise ValueError("u contains NaN or inf")
        T = u.shape[1]
        deg = self.coef_.shape[0] - 1
        est = np.zeros(u.shape[:2])
        s = None if speed_col is None else (u[:, :, speed_col] - SPEED_CENTER) / SPEED_HALF_RANGE
        for d in range(deg + 1):
            part = np.zeros(u.shape[:2])
            for ci, c in enumerate(cols):
                part += scipy.signal.oaconvolve(u[:, :, c], self.coef_[d, ci][None, :], axes=-1)[:, :T]
            est += part if d == 0 else part * s**d
        out = np.full(u.shape[:2], np.nan)
        out[:, : T - L] = est[:, L:]
        out[:, : max(0, W - 1 - L)] = np.nan
        return out

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Atomically write the fitted estimator (``torch.load(weights_only=True)``-safe)."""
        self._check_is_fitted()
        meta = {
            "params": {**self.get_params(), "sensors": list(self.sensors)},
            "n_train_samples": self.n_train_samples_,
        }
        return save_checkpoint(
            path, kind=type(self).__name__, meta=meta, tensors={"coef": torch.from_numpy(self.coef_)}
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> WienerEstimator:
        """Read an estimator written by :meth:`save`."""
        meta, tensors = load_checkpoint(
            path, kind=cls.__name__, required_meta=("params",), required_tensors=("coef",)
        )
        params = dict(meta["params"])
        params["sensors"] = tuple(params["sensors"])
        est = cls(**params)
        _, _, W, L = est._layout()
        est.coef_ = tensors["coef"].numpy().astype(np.float64)
        if est.coef_.shape[-1] != W:
            raise ValueError(f"{path}: coefficient length {est.coef_.shape[-1]} does not match {W} taps")
        est.n_taps_, est.lag_steps_ = W, L
        est.n_train_samples_ = float(meta.get("n_train_samples", 0.0))
        est.n_inputs_ = len(est.sensors)
        return est

    def describe(self) -> str:
        return json.dumps({k: (list(v) if isinstance(v, tuple) else v) for k, v in self.get_params().items()})
