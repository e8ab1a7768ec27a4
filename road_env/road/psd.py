"""PSD estimation of road profiles and ISO 8608 classification from it.

``fit_gd_n0`` fits ``log G(n) = log Gd(n0) − w·log(n/n0)`` with ``w`` fixed by least squares over the bins
inside the band, whose solution is the geometric mean of ``G(n)·(n/n0)^w``. Welch bins are uniform in ``n``,
so the fit is dominated by the (many, well-averaged) short-wave bins. The log of a Welch estimate averaging
``K`` segments is biased low by about ``1/K`` (χ² statistics): a few per cent for the default segmenting,
far inside a class, whose bounds are a factor 2 either side of its geometric mean.
"""

from __future__ import annotations

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from .iso8608 import DEFAULT_BAND, N0, W, check_positive, check_w, classify, validate_band

__all__ = ["default_nperseg", "estimate_psd", "fit_class", "fit_gd_n0"]


def default_nperseg(n: int) -> int:
    """Welch segment length for ``n`` samples: the largest power of two <= n/4 (7 half-overlapping segments or
    more), but at least ``min(n, 256)``."""
    if n <= 256:
        return n
    return max(256, 1 << int(np.floor(np.log2(n / 4))))


def estimate_psd(
    elevation: ArrayLike, dx: float, *, nperseg: int | None = None, window: str = "hann"
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One-sided displacement PSD of road profiles by Welch's method, averaged over all leading dimensions.

    Parameters
    ----------
    elevation : array_like, shape (..., N)
        Elevations [m] sampled every ``dx`` along the last axis (e.g. (n_records, n_tracks, N)).
    dx : float
        Sample spacing [m].
    nperseg : int, optional
        Welch segment length (default ``default_nperseg(N)``); 50 % overlap, mean detrended per segment.
    window : str, default "hann"
        Window passed to ``scipy.signal.welch``; ``"boxcar"`` with ``nperseg = N`` is the plain periodogram.

    Returns
    -------
    n : ndarray
        Spatial frequencies [cycles/m], ``0 … 1/(2·dx)``.
    G : ndarray
        ``Gd(n)`` [m³], same shape as ``n``.
    """
    x = np.asarray(elevation, dtype=np.float64)
    dx = check_positive("dx", dx, "m")
    if x.ndim == 0 or x.shape[-1] < 2:
        raise ValueError(f"elevation needs at least 2 samples along its last axis, got shape {x.shape}")
    N = x.shape[-1]
    seg = default_nperseg(N) if nperseg is None else int(nperseg)
    if not 2 <= seg <= N:
        raise ValueError(f"nperseg must be in [2, {N}] (the record length), got {nperseg!r}")
    n, G = scipy.signal.welch(x, fs=1.0 / dx, window=window, nperseg=seg, axis=-1)
    return n, G.reshape(-1, n.size).mean(axis=0)


def fit_gd_n0(n: ArrayLike, G: ArrayLike, band: tuple[float, float] = DEFAULT_BAND, w: float = W) -> float:
    """Least-squares ``Gd(n0)`` [m³] of ``log G = log Gd(n0) − w·log(n/n0)`` over the bins with n in ``band``.

    That is the geometric mean of ``G(n)·(n/n0)^w`` over the in-band bins with ``G > 0``. Raises
    ``ValueError`` if no such bin exists.
    """
    lo, hi = validate_band(band)
    w = check_w(w)
    n = np.asarray(n, dtype=np.float64)
    G = np.asarray(G, dtype=np.float64)
    if n.shape != G.shape:
        raise ValueError(f"n and G must have the same shape, got {n.shape} and {G.shape}")
    sel = (n >= lo) & (n <= hi) & (G > 0) & np.isfinite(G)
    if not np.any(sel):
        raise ValueError(f"no PSD bins with G > 0 inside the band [{lo!r}, {hi!r}] cycles/m")
    return float(np.exp(np.mean(np.log(G[sel]) + w * np.log(n[sel] / N0))))


def fit_class(elevation: ArrayLike, dx: float, band: tuple[float, float] = DEFAULT_BAND) -> tuple[str, float]:
    """ISO 8608 class and fitted ``Gd(n0)`` [m³] (w = 2) of profiles of shape (..., N), spacing ``dx`` [m]."""
    n, G = estimate_psd(elevation, dx)
    g = fit_gd_n0(n, G, band)
    return classify(g), g
