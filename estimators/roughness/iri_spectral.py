"""IRI from a displacement PSD: the expected value of :func:`estimators.evaluation.metrics.iri` on a Gaussian profile.

IRI is the mean absolute suspension stroke rate of the golden quarter car driven at 80 km/h, divided by the
speed. For a stationary Gaussian profile the stroke rate is Gaussian, so its mean absolute value is
``√(2/π)`` times its RMS, and the RMS follows from the profile's PSD through the car's frequency response::

    IRI = 1000 · √(2/π) · √( ∫ |H(n)|² · Gd(n) dn )      [m/km]

with ``H(n)`` the stroke rate per unit distance [1/m] per metre of elevation at spatial frequency ``n``. Two
properties of how :func:`~estimators.evaluation.metrics.iri` reads a *sampled* profile are part of ``H`` here, so the
prediction matches what that function returns on a profile sampled every ``dx``:

* the 250 mm moving average (ASTM E1926), ``k = round(0.25/dx)`` samples long when ``k > 1``: gain
  ``|sin(π n k dx) / (k sin(π n dx))|``;
* linear interpolation between samples (the slope is held over each interval): gain ``sinc²(n·dx)`` on the
  band below the Nyquist frequency, which lowers IRI by 4 % at dx = 0.25 m on an ISO w = 2 road.

On synthetic ISO roads of 4 km this agrees with the recursion within 1 % at dx = 0.083–0.28 m
(``tests/estimators/test_roughness_iri.py``).
"""

from __future__ import annotations

import numpy as np

from estimators.evaluation.metrics import IRI_SPEED_M_S, golden_car_matrices
from road_env.road import DEFAULT_BAND, iso_psd

__all__ = ["IRI_SPEED_M_S", "iri_from_gd", "iri_from_psd", "iri_gain"]

_BASELENGTH_M = 0.25


def _stroke_rate_response(n: np.ndarray) -> np.ndarray:
    """|stroke rate| per unit distance [1/m] per metre of elevation, golden car at 80 km/h, frequency n."""
    a, b = golden_car_matrices()  # states [zs, żs, zu, żu]; input: elevation (its k1/μ term)
    s = 2j * np.pi * np.asarray(n, float) * IRI_SPEED_M_S
    x = np.linalg.solve(s[:, None, None] * np.eye(4) - a, np.broadcast_to(b, (s.size, 4))[..., None])[..., 0]
    return np.abs(x[:, 1] - x[:, 3]) / IRI_SPEED_M_S


def iri_gain(n: np.ndarray, dx: float | None = None) -> np.ndarray:
    """``|H(n)|`` of the module docstring [1/m per m]; ``dx`` [m] adds the sampling effects (None: none)."""
    n = np.asarray(n, float)
    g = _stroke_rate_response(n)
    if dx is None:
        return g
    k = max(1, round(_BASELENGTH_M / dx))
    if k > 1:
        num = np.sin(np.pi * n * k * dx)
        den = k * np.sin(np.pi * n * dx)
        g = g * np.abs(np.divide(num, den, out=np.ones_like(n), where=np.abs(den) > 1e-12))
    return g * np.sinc(n * dx) ** 2


def iri_from_psd(n: np.ndarray, G: np.ndarray, dx: float | None = None) -> float:
    """Expected IRI [m/km] of a Gaussian profile of one-sided PSD ``G`` [m³] on the grid ``n`` [cycles/m].

    ``n`` must be increasing; the integral is the trapezoid rule on it (use a fine log grid).
    """
    n = np.asarray(n, float)
    G = np.asarray(G, float)
    if n.shape != G.shape or n.ndim != 1 or n.size < 2 or np.any(np.diff(n) <= 0):
        raise ValueError(
            f"n and G must be 1-D, the same length (>= 2) and n increasing; got {n.shape}, {G.shape}"
        )
    power = np.trapezoid(iri_gain(n, dx) ** 2 * G, n)
    return 1000.0 * float(np.sqrt(2.0 / np.pi * power))


def iri_from_gd(
    gd: float, dx: float | None = None, band: tuple[float, float] = DEFAULT_BAND, n_grid: int = 3000
) -> float:
    """Expected IRI [m/km] of an ISO 8608 road of ``Gd(n0) = gd`` [m³] (w = 2) limited to ``band`` [cycles/m].

    ``dx`` [m]: the profile's sample spacing (its Nyquist frequency also caps the band), as in
    :func:`iri_gain`. IRI scales with √gd.
    """
    lo, hi = band
    if dx is not None:
        hi = min(hi, 0.5 / dx)
    n = np.geomspace(lo, hi, n_grid)
    return iri_from_psd(n, iso_psd(n, 1.0), dx) * float(np.sqrt(gd))
