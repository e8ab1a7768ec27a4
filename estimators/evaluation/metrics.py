"""Scores for identified road profiles (``docs/protocols.md``): R, RMSE, NRMSE, maximum relative error, the
scores on the 30 m reference band (:mod:`estimators.band`), IRI and the ISO 8608 class of an estimate.

Pure NumPy/SciPy; importing this module does not import torch.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal

from estimators.band import highpass_distance
from road_env.validation import kmh_to_m_s

__all__ = [
    "GOLDEN_CAR",
    "golden_car_matrices",
    "iri",
    "iso_class_of_estimate",
    "max_relative_error",
    "nrmse",
    "pearson_r",
    "rmse",
    "score_record",
    "score_records",
]

#: World Bank golden quarter car, per unit sprung mass: tyre stiffness k1 [1/s²], suspension stiffness
#: k2 [1/s²], suspension damping c [1/s], unsprung/sprung mass ratio mu [-] (Sayers 1995; ASTM E1926).
GOLDEN_CAR = {"k1": 653.0, "k2": 63.3, "c": 6.0, "mu": 0.15}
#: The IRI's simulated speed [m/s] (the golden car runs at 80 km/h).
IRI_SPEED_M_S: float = kmh_to_m_s(80.0)
_IRI_BASELENGTH = 0.25  # moving-average smoothing of the profile [m]
_IRI_INIT_LENGTH = 11.0  # initial-slope base length [m]


def _pair(estimate: Any, reference: Any) -> tuple[np.ndarray, np.ndarray]:
    e = np.asarray(estimate, dtype=np.float64).ravel()
    r = np.asarray(reference, dtype=np.float64).ravel()
    if e.shape != r.shape:
        raise ValueError(f"estimate has {e.size} samples but reference has {r.size}")
    if e.size == 0:
        raise ValueError("estimate and reference are empty")
    return e, r


def pearson_r(estimate: Any, reference: Any) -> float:
    """Pearson correlation coefficient R (the paper's eq. 3); NaN if either signal is constant."""
    e, r = _pair(estimate, reference)
    de = e - e.mean()
    dr = r - r.mean()
    denom = math.sqrt(float(de @ de) * float(dr @ dr))
    return float(de @ dr) / denom if denom > 0.0 else float("nan")


def rmse(estimate: Any, reference: Any) -> float:
    """Root-mean-square error (the paper's eq. 4), in the signals' unit (m for road elevation)."""
    e, r = _pair(estimate, reference)
    return math.sqrt(float(np.mean((e - r) ** 2)))


def nrmse(estimate: Any, reference: Any) -> float:
    """RMSE divided by the (population) standard deviation of the reference [-]; 1.0 = as good as its mean."""
    e, r = _pair(estimate, reference)
    std = float(np.std(r))
    return rmse(e, r) / std if std > 0.0 else float("nan")


def max_relative_error(estimate: Any, reference: Any) -> float:
    """Largest error relative to the reference's peak magnitude: ``max_k |ŷ_k − y_k| / max_k |y_k|`` [-].

    The paper plots a "relative error" without defining it. The pointwise ratio ``|ŷ_k − y_k| / |y_k|`` is
    unbounded wherever the (zero-mean) road crosses zero, so it measures the crossings rather than the
    estimator; normalising by the peak elevation keeps the figure bounded and comparable across road classes.
    """
    e, r = _pair(estimate, reference)
    peak = float(np.max(np.abs(r)))
    return float(np.max(np.abs(e - r))) / peak if peak > 0.0 else float("nan")


def _finite_span(*signals: np.ndarray) -> slice:
    ok = np.logical_and.reduce([np.isfinite(s) for s in signals])
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        raise ValueError("no sample where estimate and reference are both finite")
    span = slice(int(idx[0]), int(idx[-1]) + 1)
    if not ok[span].all():
        raise ValueError(
            "NaNs inside the record: only leading and trailing NaNs (warm-up, lag) can be dropped"
        )
    return span


def _scores(e: np.ndarray, r: np.ndarray, suffix: str) -> dict[str, float]:
    return {
        f"r_{suffix}": pearson_r(e, r),
        f"rmse_{suffix}": rmse(e, r),
        f"nrmse_{suffix}": nrmse(e, r),
        f"max_rel_err_{suffix}": max_relative_error(e, r),
    }


def score_record(
    estimate: Any,
    reference: Any,
    *,
    dt: float,
    speed: float | np.ndarray,
    warmup_s: float = 5.0,
    band: bool = True,
    cutoff_wavelength_m: float = 30.0,
    causal: bool = False,
) -> dict[str, float]:
    """Score one estimated road record against the true one (protocols P2 / P3, ``docs/protocols.md``).

    ``causal`` chooses the band filter. ``False`` (offline, P3): zero-phase forward-backward filtering of the
    scored span. ``True`` (deployable, P2): the same 2nd-order Butterworth high-pass applied *forward only*
    (``sosfilt``) to both signals, over the whole finite span from its first sample (so the filter has
    settled by the end of the warm-up), then the warm-up is dropped. A zero-phase filter applied to a causal
    estimate would feed it future data (it lifts a lag-0 Kalman filter from R 0.55 to 0.91), so P2 band scores
    must use ``causal=True``; the matching bound weight is |B|² (``reference_power_gain(..., passes=1)``).

    The first ``warmup_s`` seconds of the record and trailing NaNs of the estimate (lag) are dropped first,
    so the scores depend only on the samples kept — an estimator's start-up transient cannot leak into them
    through the filter. Both signals then get the same treatment: the full band is scored as is; the band
    score high-passes both in distance (:func:`highpass_distance`, zero phase, odd-extension padding).

    Parameters
    ----------
    estimate, reference
        Road elevation under the wheel [m], shape ``(T,)``, on the same time axis.
    dt
        Sample interval [s].
    speed
        Vehicle speed [m/s], scalar or ``(T,)``; with a varying speed the band filter runs on a uniform
        distance grid (linear interpolation there and back).
    warmup_s
        Seconds from the record start that are not scored.
    band
        Also score the high-passed band.
    cutoff_wavelength_m
        High-pass cutoff wavelength [m].

    Returns
    -------
    dict
        ``r_full, rmse_full [m], nrmse_full, max_rel_err_full`` and, if ``band``, the same with ``_band``;
        ``n_samples`` scored.
    """
    e = np.asarray(estimate, dtype=np.float64).ravel()
    r = np.asarray(reference, dtype=np.float64).ravel()
    if e.shape != r.shape:
        raise ValueError(f"estimate has {e.size} samples but reference has {r.size}")
    if not dt > 0.0:
        raise ValueError(f"dt must be positive [s], got {dt}")
    finite = np.flatnonzero(np.isfinite(e) & np.isfinite(r))
    if finite.size == 0:
        raise ValueError("no sample where estimate and reference are both finite")
    first = max(int(finite[0]), math.ceil(warmup_s / dt - 1e-9))
    stop = int(finite[-1]) + 1
    if stop - first < 2:
        raise ValueError(f"nothing left to score after the {warmup_s} s warm-up and the NaN ends")
    # the causal band filter runs from the first finite sample (settled by the end of the warm-up)
    span = slice(int(finite[0]) if band and causal else first, stop)
    if not (np.all(np.isfinite(e[span])) and np.all(np.isfinite(r[span]))):
        raise ValueError(
            "NaNs inside the record: only leading and trailing NaNs (warm-up, lag) can be dropped"
        )
    out: dict[str, float] = {**_scores(e[first:stop], r[first:stop], "full")}
    if band:
        v = np.broadcast_to(np.asarray(speed, dtype=np.float64), e.shape)[span]
        if np.any(v <= 0.0) or not np.all(np.isfinite(v)):
            raise ValueError("speed must be positive and finite [m/s] for the distance-domain band filter")
        eh, rh = _band_filter(np.stack([e[span], r[span]]), v, dt, cutoff_wavelength_m, causal=causal)
        k0 = first - span.start
        out.update(_scores(eh[k0:], rh[k0:], "band"))
    out["n_samples"] = stop - first
    return out


def score_records(
    estimates: Any, references: Any, *, dt: float, speed: float, causal: bool, **kwargs: Any
) -> dict[str, float]:
    """Mean over records of :func:`score_record`'s ``r_band``, ``r_full`` and ``nrmse_band`` (as
    ``R_band``, ``R_full``, ``nrmse_band``); ``kwargs`` go to :func:`score_record`."""
    rows = [
        score_record(e, r, dt=dt, speed=speed, causal=causal, **kwargs)
        for e, r in zip(estimates, references, strict=True)
    ]
    return {
        "R_band": float(np.mean([r["r_band"] for r in rows])),
        "R_full": float(np.mean([r["r_full"] for r in rows])),
        "nrmse_band": float(np.mean([r["nrmse_band"] for r in rows])),
    }


def _band_filter(
    x: np.ndarray, v: np.ndarray, dt: float, cutoff_wavelength_m: float, *, causal: bool
) -> np.ndarray:
    """High-pass ``x`` (..., N) in distance for speeds ``v`` (N,) [m/s] (uniform distance grid if v varies)."""
    if np.all(v == v[0]):
        return highpass_distance(x, float(v[0]) * dt, cutoff_wavelength_m, causal=causal)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    dx = s[-1] / (len(s) - 1)
    grid = np.arange(len(s)) * dx
    flat = x.reshape(-1, x.shape[-1])
    uniform = np.stack([np.interp(grid, s, row) for row in flat])
    filt = highpass_distance(uniform, dx, cutoff_wavelength_m, causal=causal)
    return np.stack([np.interp(s, grid, row) for row in filt]).reshape(x.shape)


def golden_car_matrices() -> tuple[np.ndarray, np.ndarray]:
    k1, k2, c, mu = (GOLDEN_CAR[k] for k in ("k1", "k2", "c", "mu"))
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k2, -c, k2, c],
            [0.0, 0.0, 0.0, 1.0],
            [k2 / mu, c / mu, -(k1 + k2) / mu, -c / mu],
        ]
    )
    b = np.array([0.0, 0.0, 0.0, k1 / mu])
    return a, b


def iri(profile: Any, dx: float) -> float:
    """International Roughness Index of a longitudinal profile [m/km] (World Bank / ASTM E1926).

    The golden quarter car (:data:`GOLDEN_CAR`) is driven at 80 km/h over the profile smoothed by a 250 mm
    moving average; IRI is the mean absolute rate of suspension stroke divided by the speed, ``mean |żs − żu|
    / v``, expressed in m/km. As in ASTM E1926 the states are distance derivatives of the car's states and the
    input is the smoothed profile's slope, constant over each sample interval, so the zero-order-hold
    discretisation (matrix exponential) is exact for the linearly interpolated profile. The car starts at the
    profile's average slope over its first 11 m with zero state rates (ASTM's initialisation).

    Parameters
    ----------
    profile
        Elevation [m], uniformly spaced, shape ``(N,)``; must be finite.
    dx
        Sample spacing [m].

    Returns
    -------
    float
        IRI [m/km] (numerically mm/m).
    """
    p = np.asarray(profile, dtype=np.float64).ravel()
    if not dx > 0.0:
        raise ValueError(f"dx must be positive [m], got {dx}")
    if not np.all(np.isfinite(p)):
        raise ValueError("profile contains NaN or inf")
    k = max(1, round(_IRI_BASELENGTH / dx))
    if p.size < k + 2:
        raise ValueError(f"profile needs more than {k + 1} samples for IRI, got {p.size}")
    smooth = np.convolve(p, np.full(k, 1.0 / k), mode="valid") if k > 1 else p
    slope = np.diff(smooth) / dx
    a, b = golden_car_matrices()
    # Exact ZOH discretisation over one sample interval dx / v via the block matrix exponential.
    m = np.zeros((5, 5))
    m[:4, :4] = a
    m[:4, 4] = b
    e = scipy.linalg.expm(m * (dx / IRI_SPEED_M_S))
    ad, bd = e[:4, :4], e[:4, 4]
    n_init = min(len(smooth) - 1, max(1, round(_IRI_INIT_LENGTH / dx)))
    s0 = (smooth[n_init] - smooth[0]) / (n_init * dx)
    x0 = np.array([s0, 0.0, s0, 0.0])
    _, _, x = scipy.signal.dlsim(
        (ad, bd[:, None], np.eye(4), np.zeros((4, 1)), dx / IRI_SPEED_M_S), slope, x0=x0
    )
    # x[i] is the state at the start of interval i; the ASTM sum uses the states after each interval.
    x_end = np.vstack([x[1:], ad @ x[-1] + bd * slope[-1]])
    return float(np.mean(np.abs(x_end[:, 0] - x_end[:, 2]))) * 1000.0


def iso_class_of_estimate(
    estimate: Any, dx: float, band: tuple[float, float] | None = None
) -> tuple[str, float]:
    """ISO 8608 class of an identified profile, from its PSD: ``road_env.road.fit_class`` (Gd(n0) fitted, w =
    2).

    Leading and trailing NaNs (delay taps, lag) are dropped first.

    Parameters
    ----------
    estimate
        Identified elevation [m] sampled every ``dx`` [m].
    dx
        Sample spacing [m] (``speed * dt`` for a constant-speed record).
    band
        Spatial band [cycles/m] of the fit; ``None`` uses ``road_env.road.DEFAULT_BAND``.

    Returns
    -------
    (class, gd_n0)
        The class letter and the fitted Gd(n0) [m³].
    """
    from road_env.road import fit_class  # lazy: the road package does not depend on estimators

    e = np.asarray(estimate, dtype=np.float64).ravel()
    e = e[_finite_span(e)]
    if band is None:
        return fit_class(e, dx)
    return fit_class(e, dx, band=band)
