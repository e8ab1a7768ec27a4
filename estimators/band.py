"""The reference band: a 2nd-order Butterworth high-pass in *distance* with a 30 m cutoff wavelength.

Body accelerations carry almost no information about road waves longer than a few tens of metres, so estimates
are scored on the road with those waves removed (see ``docs/protocols.md``). The same filter weights the
training of the linear estimator (:class:`~estimators.models.wiener.WienerEstimator`), so the quantity it
minimises and the quantity it is scored on are one function — this module.

* ``causal=True``: forward only (``scipy.signal.sosfilt`` from rest): power gain |B|², and sample k depends on
  samples <= k only — the P2 (deployable) score.
* ``causal=False``: forward and backward (``scipy.signal.sosfiltfilt``): zero phase, power gain |B|⁴ — the P3
  (offline) score.

>>> import numpy as np
>>> s = np.arange(20000) * 0.25  # distance [m], every 0.25 m
>>> long, short = np.sin(2 * np.pi * s / 300.0), np.sin(2 * np.pi * s / 3.0)  # 300 m and 3 m waves
>>> print(f"{np.std(highpass_distance(long, 0.25)):.3f} {np.std(highpass_distance(short, 0.25)):.3f}")
0.000 0.707
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.signal

__all__ = ["REFERENCE_CUTOFF_M", "highpass_distance", "highpass_sos", "highpass_time", "reference_power_gain"]

#: Cutoff wavelength of the reference high-pass [m].
REFERENCE_CUTOFF_M = 30.0


def highpass_sos(dx: float, cutoff_wavelength_m: float = REFERENCE_CUTOFF_M, order: int = 2) -> np.ndarray:
    """Second-order sections of the reference high-pass for samples ``dx`` [m] apart (streaming users run it
    with ``scipy.signal.sosfilt(..., zi=...)``; :func:`highpass_distance` filters whole signals)."""
    if not dx > 0.0 or not cutoff_wavelength_m > 0.0:
        raise ValueError(
            f"dx [m] and cutoff_wavelength_m [m] must be positive, got {dx}, {cutoff_wavelength_m}"
        )
    fs = 1.0 / dx
    fc = 1.0 / cutoff_wavelength_m
    if fc >= 0.5 * fs:
        raise ValueError(
            f"cutoff {fc} cycles/m is above the Nyquist frequency {0.5 * fs} cycles/m of dx={dx} m"
        )
    return scipy.signal.butter(order, fc, btype="highpass", fs=fs, output="sos")


def highpass_distance(
    y: Any,
    dx: float,
    cutoff_wavelength_m: float = REFERENCE_CUTOFF_M,
    order: int = 2,
    *,
    causal: bool = False,
    pad_m: float | None = None,
) -> np.ndarray:
    """High-pass filter a signal sampled uniformly in distance.

    Parameters
    ----------
    y : array_like, shape (..., N)
        Signal, filtered along the last axis.
    dx : float
        Sample spacing [m]; for a time series at constant speed ``v`` [m/s] and interval ``dt`` [s], ``v * dt``.
    cutoff_wavelength_m : float
        Cutoff wavelength [m]; longer waves are removed.
    order : int
        Butterworth order of one pass.
    causal : bool
        Forward only (True) or forward and backward (False, zero phase).
    pad_m : float or None
        Zero phase only: length [m] of the odd extension at each end (scipy's few samples by default; two
        cutoff wavelengths leave a short stretch's edges free of the long waves' transient).

    Returns
    -------
    ndarray, same shape as ``y``
    """
    sos = highpass_sos(dx, cutoff_wavelength_m, order)
    x = np.asarray(y, dtype=np.float64)
    if causal:
        return scipy.signal.sosfilt(sos, x, axis=-1)
    if pad_m is None:
        return scipy.signal.sosfiltfilt(sos, x, axis=-1)
    pad = min(x.shape[-1] - 1, round(pad_m / dx))
    return scipy.signal.sosfiltfilt(sos, x, axis=-1, padtype="odd", padlen=pad)


def highpass_time(
    y: Any,
    speed: float,
    dt: float,
    cutoff_wavelength_m: float = REFERENCE_CUTOFF_M,
    *,
    causal: bool = True,
) -> np.ndarray:
    """:func:`highpass_distance` for a time series ``y`` (..., T) sampled every ``dt`` [s] at a constant
    ``speed`` [m/s] (distance spacing ``speed * dt``)."""
    return highpass_distance(y, float(speed) * float(dt), cutoff_wavelength_m, causal=causal)


def reference_power_gain(
    n: Any, cutoff_wavelength_m: float | None = REFERENCE_CUTOFF_M, passes: int = 2
) -> np.ndarray:
    """Power gain |W|² of the reference filter at spatial frequencies ``n`` [cycles/m].

    A 2nd-order Butterworth high-pass has |B|² = r⁴/(1 + r⁴) with r = n·cutoff; forward and backward
    (``passes=2``, P3) |W|² = (|B|²)², forward only (``passes=1``, P2) |W|² = |B|². ``None`` means the full band
    (gain 1).

    >>> float(reference_power_gain(1 / 30.0, passes=1))
    0.5
    """
    if passes not in (1, 2):
        raise ValueError(f"passes must be 1 (causal) or 2 (zero phase), got {passes!r}")
    if cutoff_wavelength_m is None:
        return np.ones_like(np.asarray(n, float))
    r4 = (np.asarray(n, float) * cutoff_wavelength_m) ** 4
    return (r4 / (1.0 + r4)) ** passes
