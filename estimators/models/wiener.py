"""Long-window linear (Wiener / FIR) road estimator with a stated lag, learned from data (P2).

At output position ``p`` (the road under the front-left wheel at sample ``p``) the estimate is a linear
combination of every input channel over the window ``[p − window_s, p + lag_s]``::

    ŷ[p] = Σ_d s(p+L)^d Σ_c Σ_j w[d, c, j] · x_c[p + L − j],   j = 0 … W−1,  W = window/dt + L + 1

with ``s`` the normalised speed ``(v − 65 km/h) / 35 km/h`` when a ``"speed"`` column is among the sensors and
``speed_degree > 0`` (gain scheduling: one model across 30–100 km/h), else ``s^0 = 1`` only.

For a linear vehicle on a Gaussian road the best estimator is linear, so with a long enough window and enough
data this *is* the best causal linear estimator at the lag — the "causal bound" of ``road-env evaluate`` is this
estimator fitted on one condition. A linear map is scale-equivariant, so the ×16 amplitude range of road classes
A–E needs no input normalisation; records are weighted by the inverse variance of their (weighted) target so
every class counts equally in the fit.

The fit is ridge least squares on the exact windowed rows (the "covariance method"; the FFT "autocorrelation
method" scores 0.04 lower in R at lag 0, from its bias at the window's edges). The normal equations ``Σ φφᵀ``, ``Σ φy`` are
accumulated record by record, so training scales to hours of driving and can be checkpointed and resumed
(:mod:`estimators.training.wiener`). Hand-written (a few lines of NumPy) because the accumulation across
records, the per-record weighting and the speed schedule are what a generic solver lacks. With
``weighting="band"`` (the default) inputs and target are first high-passed *causally* in distance by the
reference band filter (:mod:`estimators.band`), so the fit minimises the P2 band error the score measures; the
estimator still returns the unfiltered road estimate (a linear filter commutes with the weighting).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.signal
import torch
from numpy.lib.stride_tricks import sliding_window_view

from estimators.band import highpass_time
from road_env.validation import check_memory, choice, kmh_to_m_s

from .base import RoadEstimator, check_sensors, lag_in_samples
from .records import as_input_records, restore_form

__all__ = ["SPEED_CENTER", "SPEED_HALF_RANGE", "WienerEstimator", "WienerStats"]

WEIGHTINGS = ("band", "band_zero_phase", "full")
_PASSES = {"band": 1, "band_zero_phase": 2, "full": 0}
SPEED_CENTER = kmh_to_m_s(65.0)  # [m/s]
SPEED_HALF_RANGE = kmh_to_m_s(35.0)  # [m/s]
_WEIGHT_SETTLE_S = 3.0  # seconds dropped after the causal weighting filter starts from rest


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


@dataclass(frozen=True)
class _Layout:
    cols: list[int]  # filtered channels
    speed_col: int | None
    n_taps: int  # W
    lag: int  # L
    n_sensors: int


class WienerEstimator(RoadEstimator):
    """Linear FIR (Wiener) estimator of the front-left road over a long input window, at a stated lag.

    Parameters
    ----------
    sensors : tuple of str or None
        Channel names of the columns of ``u``; ``None``: unnamed channels, all filtered (their number is set by
        ``fit``). A ``"speed"`` column [m/s] is used for gain scheduling (and for the band weighting in ``fit``);
        the others are filtered.
    lag_s : float
        Estimation lag [s], a whole number of samples: the estimate of the road at sample ``p`` uses inputs up
        to ``p + lag_s``.
    window_s : float
        Input history before the estimated sample [s] (the window is ``window_s + lag_s`` long).
    speed_degree : int
        Degree of the polynomial speed schedule (0: one filter for all speeds; needs a ``"speed"`` sensor if
        > 0).
    weighting : {"band", "band_zero_phase", "full"}
        ``"band"``: minimise the causally 30 m high-passed error (|B|², the P2 band score);
        ``"band_zero_phase"``: the same filter twice (|B|⁴, the P3 zero-phase band score); ``"full"``: raw error.
    ridge : float
        Relative Tikhonov regularisation (times the mean diagonal of the normal matrix).
    dt : float
        Sample interval [s].
    cutoff_wavelength_m : float
        Band-weighting high-pass wavelength [m].
    row_stride : int
        Use every ``row_stride``-th time step as a least-squares row (adjacent rows are nearly collinear; 2
        halves the fit time at no measurable loss).
    dense_s : float
        Taps over the newest ``dense_s + lag_s`` [s] are free.
    block : int
        Older taps share one weight per ``block`` samples (``block=1``: every tap free). Long windows need
        this to stay cheap.

    Attributes
    ----------
    coef_ : ndarray, shape (speed_degree + 1, n_channels, n_taps_)
        FIR taps per speed power and channel; tap j multiplies the input j samples before ``p + lag``.
    n_taps_, lag_steps_, n_inputs_, n_features_in_ : int
    n_train_samples_ : float
        Samples the fit saw.
    """

    _fitted_marker = "coef_"

    def __init__(
        self,
        sensors: tuple[str, ...] | None = ("heave_acc", "pitch_acc"),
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
    def _validate_params(self) -> None:
        self._layout(1 if self.sensors is None else None)

    def _layout(self, n_columns: int | None = None) -> _Layout:
        """Filtered-channel columns, the speed column (or None), taps W and lag steps L."""
        sensors = check_sensors(self.sensors)
        if sensors is None:
            n = n_columns if n_columns is not None else getattr(self, "n_inputs_", None)
            if n is None:
                raise ValueError("sensors=None: the number of channels is known only after fit")
            sensors = tuple(f"x{i}" for i in range(int(n)))
        if not (isinstance(self.dt, (int, float, np.floating)) and np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a finite number > 0 [s], got {self.dt!r}")
        L = lag_in_samples(self.lag_s, self.dt)
        if not (np.isfinite(self.window_s) and self.window_s > 0):
            raise ValueError(f"window_s must be a finite number > 0 [s], got {self.window_s!r}")
        if not isinstance(self.speed_degree, (int, np.integer)) or self.speed_degree < 0:
            raise ValueError(f"speed_degree must be an integer >= 0, got {self.speed_degree!r}")
        if not isinstance(self.block, (int, np.integer)) or self.block < 1:
            raise ValueError(f"block must be an integer >= 1 [samples], got {self.block!r}")
        if not isinstance(self.row_stride, (int, np.integer)) or self.row_stride < 1:
            raise ValueError(f"row_stride must be an integer >= 1, got {self.row_stride!r}")
        choice("weighting", self.weighting, WEIGHTINGS)
        cols = [i for i, s in enumerate(sensors) if s != "speed"]
        speed_col = sensors.index("speed") if "speed" in sensors else None
        if not cols:
            raise ValueError("sensors need at least one channel other than 'speed'")
        if self.speed_degree > 0 and speed_col is None:
            raise ValueError(f"speed_degree={self.speed_degree} needs a 'speed' column in sensors {sensors}")
        W = round(self.window_s / self.dt) + L + 1
        return _Layout(cols, speed_col, W, L, len(sensors))

    def _basis(self, W: int, L: int) -> np.ndarray:
        """Tap basis (W, n_b): one column per tap over the newest ``dense_s + lag_s``, older taps summed in
        blocks of ``block`` samples (a long memory at a fraction of the parameters; 1 = all taps free)."""
        if not isinstance(self.block, (int, np.integer)) or self.block < 1:
            raise ValueError(f"block must be an integer >= 1 [samples], got {self.block!r}")
        n_dense = self._n_dense(W, L)
        starts = list(range(n_dense)) + list(range(n_dense, W, int(self.block)))
        P = np.zeros((W, len(starts)))
        for i, a in enumerate(starts):
            P[a : (a + 1 if a < n_dense else min(W, a + int(self.block))), i] = 1.0
        return P

    def _n_dense(self, W: int, L: int) -> int:
        return min(W, round(self.dense_s / self.dt) + L + 1) if self.block > 1 else W

    # ------------------------------------------------------------------ fitting
    def new_stats(self, n_inputs: int | None = None) -> WienerStats:
        """Empty correlation sums for this estimator's layout (``n_inputs`` channels if ``sensors=None``)."""
        lay = self._layout(n_inputs)
        n_dense = self._n_dense(lay.n_taps, lay.lag)
        n_b = n_dense + -(
            -(lay.n_taps - n_dense) // int(self.block)
        )  # the basis's columns, before building it
        n_f = (int(self.speed_degree) + 1) * len(lay.cols) * n_b
        check_memory(
            f"a WienerEstimator with window_s={self.window_s!r} ({n_f} weights)",
            8.0 * n_f * n_f,
            "use a shorter window_s or a larger block (the shipped ones: 12 s, block 5)",
        )
        return WienerStats.empty(n_f)

    def _weight(self, x: np.ndarray, speed: float) -> np.ndarray:
        """The fit weighting (reference band filter, ``_PASSES[weighting]`` causal passes) along the last axis."""
        for _ in range(_PASSES[self.weighting]):
            x = highpass_time(x, speed, self.dt, self.cutoff_wavelength_m, causal=True)
        return x

    def accumulate(self, stats: WienerStats, u: Any, y: Any, speed: Any = None) -> WienerStats:
        """Add records to ``stats`` (in place; returned). ``u`` as in :meth:`predict`, ``y`` the road [m];
        ``speed`` [m/s] per record (scalar or one per record) if there is no ``"speed"`` column."""
        us, ys, _ = self._check_fit_data(u, y, None if self.sensors is None else len(self.sensors))
        lay = self._layout(us[0].shape[1])
        speeds = self._record_speeds(us, lay.speed_col, speed)
        deg, W, L = int(self.speed_degree), lay.n_taps, lay.lag
        P = self._basis(W, L)
        settle = round(_WEIGHT_SETTLE_S / self.dt) if self.weighting != "full" else 0
        for rec, yr, v in zip(us, ys, speeds, strict=True):
            x = self._weight(rec[:, lay.cols].T, v)[:, settle:]
            t = self._weight(yr, v)[settle:]
            if x.shape[1] < 2 * W:
                raise ValueError(
                    f"u has {rec.shape[0]} samples; records must be longer than "
                    f"{2 * W * self.dt + settle * self.dt:.2f} s ({2 * W + settle} samples) for this window"
                )
            wgt = 1.0 / max(float(np.var(t)), 1e-300)
            s = (v - SPEED_CENTER) / SPEED_HALF_RANGE
            # rows: steps k = W-1 … T-1 (every `row_stride`-th); columns (c, j): x_c[k - j]
            X = np.concatenate([sliding_window_view(xc, W)[:: self.row_stride, ::-1] @ P for xc in x], axis=1)
            tgt = t[W - 1 - L : t.shape[0] - L][:: self.row_stride]
            sp = np.power(s, np.arange(deg + 1))
            stats.gram += wgt * np.kron(np.outer(sp, sp), X.T @ X)
            stats.cross += wgt * np.kron(sp, X.T @ tgt)
            stats.n += X.shape[0]
            stats.n_records += 1
        return stats

    def fit_stats(self, stats: WienerStats, n_inputs: int | None = None) -> WienerEstimator:
        """Solve the normal equations from accumulated sums; returns self."""
        lay = self._layout(n_inputs)
        if stats.n_records == 0:
            raise ValueError("no records accumulated; nothing to fit")
        deg, n_ch = int(self.speed_degree), len(lay.cols)
        P = self._basis(lay.n_taps, lay.lag)
        n_f = (deg + 1) * n_ch * P.shape[1]
        if stats.gram.shape != (n_f, n_f):
            raise ValueError(f"stats have {stats.gram.shape[0]} features, this layout needs {n_f}")
        G = 0.5 * (stats.gram + stats.gram.T)
        scale = float(np.mean(np.diag(G)))
        if not (np.isfinite(G).all() and np.isfinite(stats.cross).all()):
            raise ValueError(
                "the accumulated training sums hold NaN or inf; the training data are not finite"
            )
        if scale <= 0.0:
            raise ValueError("the training inputs carry no signal (all zero after weighting); nothing to fit")
        coef = np.linalg.solve(G + float(self.ridge) * scale * np.eye(n_f), stats.cross)
        self.coef_ = coef.reshape(deg + 1, n_ch, P.shape[1]) @ P.T
        self.n_taps_, self.lag_steps_ = lay.n_taps, lay.lag
        self.n_train_samples_ = float(stats.n)
        self.n_inputs_ = self.n_features_in_ = lay.n_sensors
        return self

    def fit(self, u: Any, y: Any, speed: Any = None) -> WienerEstimator:
        """Fit on records ``u`` (see :meth:`predict`) and front-left road ``y`` [m]; ``speed`` [m/s] per record
        when there is no ``"speed"`` column (needed by the band weighting). Returns self."""
        for name in ("coef_", "n_inputs_", "lag_steps_"):
            if hasattr(self, name):
                delattr(self, name)
        n = as_input_records(u)[0][0].shape[1]  # the channels of unnamed sensors
        return self.fit_stats(self.accumulate(self.new_stats(n), u, y, speed), n)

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
        if sp is None or not np.all(np.isfinite(sp)) or np.any(sp <= 0):
            raise ValueError(f"speed must be > 0 [m/s], scalar or one per record ({len(us)}), got {speed!r}")
        return [float(v) for v in sp]

    # ------------------------------------------------------------------ inference
    def predict(self, u: Any) -> np.ndarray | list[np.ndarray]:
        """Front-left road estimate [m] aligned with the input's time axis: element ``p`` estimates the road at
        sample ``p``; the first ``window_s / dt`` positions (taps missing) and the last ``lag_s / dt`` are NaN.

        ``u``: ``(T, n_sensors)`` SI signals, a list of such records, or ``(n_records, T, n_sensors)``.
        """
        self._check_is_fitted()
        us, form = as_input_records(u)
        outs = [self.predict_batch(rec[None])[0] for rec in us]
        return restore_form(outs, form)

    def predict_batch(self, u: np.ndarray) -> np.ndarray:
        """:meth:`predict` for an array ``(n_records, T, n_sensors)`` in one vectorised pass."""
        self._check_is_fitted()
        lay = self._layout()
        us, form = self._check_inputs(u, lay.n_sensors)
        if form == "list":
            raise ValueError(
                "predict_batch needs equal-length records as one (n_records, T, n_sensors) array"
            )
        u = np.stack(us)
        T, W, L = u.shape[1], lay.n_taps, lay.lag
        deg = self.coef_.shape[0] - 1
        est = np.zeros(u.shape[:2])
        s = None if lay.speed_col is None else (u[:, :, lay.speed_col] - SPEED_CENTER) / SPEED_HALF_RANGE
        for d in range(deg + 1):
            part = np.zeros(u.shape[:2])
            for ci, c in enumerate(lay.cols):
                part += scipy.signal.oaconvolve(u[:, :, c], self.coef_[d, ci][None, :], axes=-1)[:, :T]
            est += part if d == 0 else part * s**d
        out = np.full(u.shape[:2], np.nan)
        out[:, : T - L] = est[:, L:]
        out[:, : max(0, W - 1 - L)] = np.nan
        return out

    def stream_batch(self, u: np.ndarray) -> np.ndarray:
        """The estimate as the stepper returns it, at every input sample ``k`` (of the road at ``k − L``), with
        zero input before the record: ``(n_records, T)`` for ``u`` ``(n_records, T, n_sensors)``, no NaN."""
        self._check_is_fitted()
        W, L = self.n_taps_, self.lag_steps_
        pad = np.concatenate([np.zeros((u.shape[0], W - 1, u.shape[2])), u], axis=1)
        return self.predict_batch(pad)[:, W - 1 - L : W - 1 - L + u.shape[1]]

    # ------------------------------------------------------------------ streaming
    def stepper(self, n_envs: int = 1) -> Any:
        """The FIR step by step for ``n_envs`` environments (:class:`~estimators.streaming.fir.FIRStepper`),
        with the block-tied taps declared so that the stepper can compute them ahead."""
        from estimators.streaming.fir import FIRStepper

        self._check_is_fitted()
        lay = self._layout()
        return FIRStepper(
            self.coef_,
            lag_steps=lay.lag,
            columns=lay.cols,
            n_sensors=lay.n_sensors,
            n_envs=n_envs,
            speed_column=lay.speed_col,
            speed_center=SPEED_CENTER,
            speed_half_range=SPEED_HALF_RANGE,
            tied=(self._n_dense(lay.n_taps, lay.lag), int(self.block)),
        )

    # ------------------------------------------------------------------ persistence
    def _get_state(self) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
        meta = {"n_inputs": int(self.n_inputs_), "n_train_samples": float(self.n_train_samples_)}
        return meta, {"coef": torch.from_numpy(self.coef_)}

    def _set_state(self, meta: dict[str, Any], tensors: dict[str, torch.Tensor]) -> None:
        self.n_inputs_ = self.n_features_in_ = int(meta["n_inputs"])
        lay = self._layout(self.n_inputs_)
        coef = tensors["coef"].numpy().astype(np.float64)
        shape = (int(self.speed_degree) + 1, len(lay.cols), lay.n_taps)
        self.coef_ = self._check_shape("coef", coef, shape)
        self.n_taps_ = lay.n_taps
        self.n_train_samples_ = float(meta["n_train_samples"])


def linear_part(sensors, lag_s: float, dt, settings: dict[str, Any] | None) -> WienerEstimator:
    """An unfitted :class:`WienerEstimator` with an owner's ``sensors``, ``lag_s`` and ``dt`` and its ``linear``
    ``settings`` (the other keyword arguments; the owners are the bank and the neural estimator)."""
    extra = dict(settings or {})
    own = {"sensors", "lag_s", "dt"}
    bad = sorted(set(extra) & own)
    if bad:
        raise ValueError(f"linear must not set {bad}: they are this estimator's own settings")
    valid = set(WienerEstimator._get_param_names()) - own
    unknown = sorted(set(extra) - valid)
    if unknown:
        raise ValueError(f"unknown linear settings {unknown}; valid: {sorted(valid)}")
    return WienerEstimator(sensors=tuple(sensors), lag_s=lag_s, dt=dt, **extra)
