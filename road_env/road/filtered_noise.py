"""The paper's road model: filtered white noise for the left track, a 2nd-order left/right transfer function.

Left track (the paper's shaping filter, in distance s [m])::

    dq/ds + 2π·n_lo·q = 2π·n0·√Gd(n0)·w(s),

``w`` unit white noise (one-sided PSD 1 per cycle/m, i.e. ``E[w(s)w(s')] = ½δ(s − s')``). Its PSD is
``Gd(n0)·n0²/(n² + n_lo²)``: the ISO line for ``n ≫ n_lo`` and flattening below ``n_lo`` (half the ISO value
at ``n = n_lo``, within 20 % from ``2·n_lo`` up). This is an Ornstein–Uhlenbeck process, discretised
exactly: ``q[k+1] = a·q[k] + σ·ξ[k]`` with ``a = exp(−2π·n_lo·dx)``, ``σ² = (1 − a²)·π·n0²·Gd(n0)/(2·n_lo)``
(the stationary variance times ``1 − a²``) and ``ξ[k] ~ N(0, 1)`` — no Euler error at any ``dx``; the
samples' PSD is exactly the AR(1) spectrum ``2σ²·dx/(1 − 2a·cos(2πn·dx) + a²)``, i.e. the continuous one plus
its aliases (at 2.83 cycles/m: +1 % for dx = 0.02 m, +7 % for 0.05 m, +31 % for 0.1 m). The filter is not
band-limited above ``band[1]``: its ``n⁻²`` spectrum continues to the grid's Nyquist frequency ``1/(2·dx)``.

Right track (the paper's eqs. 7–14): the right white noise is the left one through
``Gxy(s) = (a0 + a1·s + a2·s²)/(b0 + b1·s + b2·s²)`` (eq. 8), realised in the state-space form of eqs. 12–14
(``coherence_state_space``), and then through the same shaping filter. ``s`` is the Laplace variable of
distance [rad/m]. The coefficients are fitted to the isotropic coherency ``γ(n) = 2πnL·K₁(2πnL)``
(``coherence``): γ depends on ``n`` only through ``x = 2πnL``, so one fit of ``|g(jx)|`` to ``x·K₁(x)`` in
the normalised variable ``p = s·L`` serves every track width (``a_i ← a_i·L^i``, ``b_i ← b_i·L^i``).
``γ(0) = 1`` fixes ``a0 = b0 = 1``; the other four coefficients come from ``scipy.optimize.least_squares`` on
400 log-spaced ``x`` in [0.01, 20], all >= 0 (``fit_coherence_tf``). Result:
``g(p) = (1 + 0.0144539·p²)/(1 + 1.619503·p + 0.561680·p²)``, max ``|g(jx)| − γ`` error 0.025 (``a1`` ends on
its bound 0; a 2nd-order rational cannot follow K₁'s exponential tail).

Filtering alone would make the right track a deterministic function of the left one (coherence 1 at every
frequency). So that the magnitude-squared coherence is ``|Gxy|² ≈ γ²`` and the right PSD still equals the left
one, an independent white noise is added through the power-complementary filter ``Hc(s) = C(s)/B(s)`` with
``|Gxy(jΩ)|² + |Hc(jΩ)|² = 1``: ``C(p)C(−p) = B(p)B(−p) − A(p)A(−p) = c1²p⁴ − c0²p²`` gives
``C(p) = c0·p + c1·p²`` with ``c1 = √(b2² − a2²)``, ``c0 = √(b1² − a1² − 2·b2 + 2·a2)`` (minimum phase). Both
filters are discretised with the bilinear transform, which maps the jΩ axis onto the unit circle and so keeps
the power complementarity exact on the grid.

Limitation (inherent to a causal rational ``Gxy``): the isotropic cross-spectrum is real (γ·Gd), but a causal
low-pass has a phase lag, here −27° at ``x = 0.3`` (γ = 0.92), −75° at ``x = 1`` (γ = 0.60), −87° where γ = ½
(``x ≈ 1.26``, n ≈ 0.16 cycles/m for L = 1.22 m). The fit matches the coherence *magnitude*; the real part of
the L/R cross-spectrum, which sets the roll excitation, is smaller than the isotropic model's. The FFT method
(``synthesize_elevations``) has the exact zero-phase coherency and is the default.

The recursions start from zero and run ``6/(2π·n_lo·dx)`` warm-up samples (six time constants of the slowest
filter; residual non-stationary variance ``e⁻¹²``) that are discarded. All records and tracks run in one
``scipy.signal.lfilter`` call per filter, vectorised over records.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.special import k1

from .iso8608 import (
    DEFAULT_BAND,
    N0,
    check_positive,
    check_rng,
    check_synthesis_args,
)

__all__ = [
    "COHERENCE_TF_DEN",
    "COHERENCE_TF_NUM",
    "coherence_state_space",
    "coherence_transfer_functions",
    "filtered_white_noise",
    "fit_coherence_tf",
]

#: Fitted normalised numerator (a0, a1, a2) of Gxy(p), p = s·L, ascending powers (see the module docstring).
COHERENCE_TF_NUM: tuple[float, float, float] = (1.0, 0.0, 0.0144539)
#: Fitted normalised denominator (b0, b1, b2) of Gxy(p), ascending powers.
COHERENCE_TF_DEN: tuple[float, float, float] = (1.0, 1.619503, 0.561680)

#: Warm-up length in time constants 1/(2π·n_lo) of the shaping filter.
WARMUP_TIME_CONSTANTS = 6.0


def fit_coherence_tf(x: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Least-squares fit of ``|g(jx)|``, ``g(p) = (1 + a1·p + a2·p²)/(1 + b1·p + b2·p²)``, to ``γ = x·K₁(x)``.

    Parameters
    ----------
    x : ndarray, optional
        Normalised frequencies ``x = 2πnL`` to fit on; default 400 log-spaced points in [0.01, 20].

    Returns
    -------
    num, den : ndarray
        ``(1, a1, a2)`` and ``(1, b1, b2)`` in ascending powers of ``p = s·L`` (``COHERENCE_TF_NUM/DEN``
        hold the result of the default call, rounded to 6 significant digits).
    """
    x = np.geomspace(1e-2, 20.0, 400) if x is None else np.asarray(x, dtype=np.float64)
    target = x * k1(x)
    jx = 1j * x

    def residual(p: NDArray[np.float64]) -> NDArray[np.float64]:
        a1, a2, b1, b2 = p
        return np.abs((1 + a1 * jx + a2 * jx**2) / (1 + b1 * jx + b2 * jx**2)) - target

    fit = least_squares(residual, x0=[0.5, 0.0, 1.5, 0.5], bounds=(0.0, np.inf), xtol=1e-12, ftol=1e-12)
    a1, a2, b1, b2 = fit.x
    return np.array([1.0, a1, a2]), np.array([1.0, b1, b2])


def coherence_transfer_functions(
    track: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``Gxy(s)`` and its power complement ``Hc(s)`` for tracks ``track`` [m] apart, ``s`` in rad/m.

    Returns
    -------
    num_g, num_c, den : ndarray
        Ascending-power coefficients ``(a0, a1, a2)`` of Gxy, ``(0, c0, c1)`` of Hc, and ``(b0, b1, b2)`` of
        their common denominator.
    """
    L = check_positive("track", track, "m")
    scale = L ** np.arange(3)
    a = np.asarray(COHERENCE_TF_NUM) * scale
    b = np.asarray(COHERENCE_TF_DEN) * scale
    c1 = math.sqrt(b[2] ** 2 - a[2] ** 2)
    c0 = math.sqrt(b[1] ** 2 - a[1] ** 2 - 2 * b[0] * b[2] + 2 * a[0] * a[2])
    return a, np.array([0.0, c0, c1]), b


def coherence_state_space(
    num: NDArray[np.float64], den: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """State space ``(A, B, C, D)`` of ``(a0 + a1 s + a2 s²)/(b0 + b1 s + b2 s²)`` in the form of eqs. 12–14.

    States ``x1 = L⁻¹[s⁻¹M]``, ``x2 = L⁻¹[s⁻²M]``: ``ẋ1 = (Wx − b1·x1 − b0·x2)/b2``, ``ẋ2 = x1``,
    ``Wy = (a1 − a2·b1/b2)·x1 + (a0 − a2·b0/b2)·x2 + (a2/b2)·Wx``.
    """
    a0, a1, a2 = (float(v) for v in num)
    b0, b1, b2 = (float(v) for v in den)
    A = np.array([[-b1 / b2, -b0 / b2], [1.0, 0.0]])
    B = np.array([[1.0 / b2], [0.0]])
    C = np.array([[a1 - a2 * b1 / b2, a0 - a2 * b0 / b2]])
    D = np.array([[a2 / b2]])
    return A, B, C, D


def _digital(num: NDArray[np.float64], den: NDArray[np.float64], dx: float) -> tuple[NDArray, NDArray]:
    """Bilinear discretisation of the eqs. 12–14 realisation, as an ``lfilter`` (b, a) pair."""
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete(coherence_state_space(num, den), dx, method="bilinear")
    b, a = scipy.signal.ss2tf(Ad, Bd, Cd, Dd)
    return b[0], a


def filtered_white_noise(
    gd_n0: float | str,
    n_points: int,
    dx: float,
    rng: np.random.Generator,
    *,
    n_tracks: int = 2,
    track: float = 1.22,
    band: tuple[float, float] = DEFAULT_BAND,
    n_records: int = 1,
) -> NDArray[np.float64]:
    """Road elevations by the paper's filtered white noise (see the module docstring).

    Parameters
    ----------
    gd_n0 : float or str
        ``Gd(n0)`` [m³] or a class letter.
    n_points : int
        Samples per track, >= 2, at spacing ``dx``.
    dx : float
        Sample spacing [m], ``0 < dx < 1/(2·band[1])``.
    rng : numpy.random.Generator
        The only source of randomness.
    n_tracks : {1, 2}, default 2
        Left only, or left and right.
    track : float, default 1.22
        Track distance [m].
    band : (float, float), default ``DEFAULT_BAND``
        ``band[0]`` is the shaping filter's corner ``n_lo`` [cycles/m]; ``band[1]`` only bounds ``dx`` (the
        filter is not band-limited above it).
    n_records : int, default 1
        Independent records.

    Returns
    -------
    ndarray, shape (n_records, n_tracks, n_points)
        Elevations [m], zero-mean, stationary variance ``π·n0²·Gd(n0)/(2·n_lo)`` per sample.
    """
    gd, n_points, dx, band, n_records, n_tracks, track = check_synthesis_args(
        gd_n0, n_points, dx, band, n_records, n_tracks, track
    )
    rng = check_rng(rng)

    alpha = 2.0 * np.pi * band[0]  # shaping-filter pole [rad/m]
    a = math.exp(-alpha * dx)
    var = np.pi * N0**2 * gd / (2.0 * band[0])
    sigma = math.sqrt(var * (1.0 - a * a))
    n_warm = math.ceil(WARMUP_TIME_CONSTANTS / (alpha * dx))

    xi = rng.standard_normal((n_records, n_tracks, n_warm + n_points))
    if n_tracks == 2:
        num_g, num_c, den = coherence_transfer_functions(track)
        bg, ag = _digital(num_g, den, dx)
        bc, ac = _digital(num_c, den, dx)
        # Right white noise: Gxy·(left noise) + Hc·(independent noise); unit variance, white by construction.
        left = scipy.signal.lfilter(bg, ag, xi[:, 0], axis=-1)
        xi[:, 1] = left + scipy.signal.lfilter(bc, ac, xi[:, 1], axis=-1)
    q = scipy.signal.lfilter([sigma], [1.0, -a], xi, axis=-1)
    return np.ascontiguousarray(q[..., n_warm:])
