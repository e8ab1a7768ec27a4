"""ISO 8608 road classes, the displacement PSD, the left/right coherency of an isotropic road; validation.

Units: spatial frequency ``n`` in cycles/m, displacement PSD ``Gd`` in m³ (= m² per cycle/m, one-sided),
distances in m.

ISO 8608 writes the displacement PSD of a road as ``Gd(n) = Gd(n0)·(n/n0)^(−w)`` with ``n0 = 0.1`` cycles/m
and ``w = 2``. Class A…H is set by ``Gd(n0)``; the table gives a geometric mean per class (A: 16·10⁻⁶ m³,
each class ×4) and the class spans ×½ … ×2 of it (B: 32…128·10⁻⁶ m³). PyPI ``roadprofile`` stores the
*upper* bounds as if they were the class values (A = 32·10⁻⁶); here ``GD_N0`` holds the geometric means.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import k1

from road_env.validation import InputTypeError
from road_env.validation import positive as check_positive
from road_env.validation import real_number as _real

__all__ = [
    "DEFAULT_BAND",
    "GD_N0",
    "GD_N0_RANGE",
    "ISO_CLASSES",
    "N0",
    "W",
    "class_bounds",
    "classify",
    "coherence",
    "gd_n0",
    "iso_psd",
    "validate_band",
]

ISO_CLASSES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H")
#: Geometric-mean Gd(n0) per class [m³] (ISO 8608 table; A = 16·10⁻⁶, ×4 per class).
GD_N0: dict[str, float] = {c: 16e-6 * 4.0**i for i, c in enumerate(ISO_CLASSES)}
#: Reference spatial frequency n0 [cycles/m].
N0: float = 0.1
#: ISO 8608 waviness exponent w (Gd ∝ n^−w).
W: float = 2.0
#: Default synthesis band [cycles/m] (wavelengths 0.35 m … 91 m).
DEFAULT_BAND: tuple[float, float] = (0.011, 2.83)
#: Accepted range of a numeric Gd(n0) [m³]: open at 0; 1 m³ is about twice the top of class H (0.52 m³).
#: The cap catches a class *index* (``3``) passed where a class letter or a Gd(n0) in m³ was meant.
GD_N0_RANGE: tuple[float, float] = (0.0, 1.0)

_CLASS_LIST = ", ".join(repr(c) for c in ISO_CLASSES)


def gd_n0(road_class: str) -> float:
    """Geometric-mean ``Gd(n0)`` [m³] of an ISO 8608 class.

    Parameters
    ----------
    road_class : str
        One of ``ISO_CLASSES`` (upper case, ``"A"`` … ``"H"``).

    Raises
    ------
    ValueError
        For anything else; the message names the value and lists the valid classes (and hints at the
        upper-case spelling for ``"b"``).
    """
    if isinstance(road_class, str) and road_class in GD_N0:
        return GD_N0[road_class]
    hint = ""
    if isinstance(road_class, str) and road_class.strip().upper() in GD_N0:
        hint = f" (classes are upper case: did you mean {road_class.strip().upper()!r}?)"
    raise ValueError(f"unknown ISO 8608 road class {road_class!r}; valid classes: {_CLASS_LIST}{hint}")


def class_bounds(road_class: str) -> tuple[float, float]:
    """Lower and upper ``Gd(n0)`` bound [m³] of a class: ½ and 2 × its geometric mean (B: 32e-6, 128e-6)."""
    g = gd_n0(road_class)
    return 0.5 * g, 2.0 * g


def classify(gd_n0_value: float) -> str:
    """The ISO 8608 class whose bounds contain ``gd_n0_value`` [m³].

    Bounds are half-open, ``lower <= g < upper``, so a value exactly on a shared bound (32e-6) belongs to the
    rougher class (B). Values below class A's range return ``"A"``, above class H's return ``"H"``.
    """
    g = check_positive("gd_n0", gd_n0_value, "m^3")
    for c in ISO_CLASSES[:-1]:
        if g < class_bounds(c)[1]:
            return c
    return ISO_CLASSES[-1]


def as_gd_n0(road_class_or_gd: str | float) -> float:
    """``Gd(n0)`` [m³] from a class letter or a number in ``GD_N0_RANGE`` (0, 1] m³."""
    if isinstance(road_class_or_gd, str):
        return gd_n0(road_class_or_gd)
    try:
        g = _real("Gd(n0)", road_class_or_gd, "m^3")
    except ValueError:
        raise ValueError(
            f"road class must be one of {_CLASS_LIST} or a Gd(n0) in (0, 1] m^3, got {road_class_or_gd!r}"
        ) from None
    lo, hi = GD_N0_RANGE
    if not (math.isfinite(g) and lo < g <= hi):
        raise ValueError(
            f"Gd(n0) must be finite and in ({lo:g}, {hi:g}] m^3 (ISO classes span {class_bounds('A')[0]:g} … "
            f"{class_bounds('H')[1]:g} m^3), got {road_class_or_gd!r}; for a class pass its letter, one of "
            f"{_CLASS_LIST}"
        )
    return g


def check_w(w: Any) -> float:
    """The waviness exponent ``w`` as a float, finite and > 0 (ISO 8608: 2)."""
    return check_positive("w", w, "1")


def iso_psd(n: ArrayLike, road_class_or_gd: str | float, w: float = W) -> NDArray[np.float64]:
    """ISO 8608 displacement PSD ``Gd(n) = Gd(n0)·(n/n0)^(−w)`` [m³], one-sided.

    Parameters
    ----------
    n : array_like
        Spatial frequencies [cycles/m], finite and > 0 (the PSD is unbounded at n = 0).
    road_class_or_gd : str or float
        Class letter (``"A"`` … ``"H"``) or ``Gd(n0)`` [m³].
    w : float, default 2
        Waviness exponent.

    Returns
    -------
    ndarray
        ``Gd(n)`` with the shape of ``n``.
    """
    g = as_gd_n0(road_class_or_gd)
    w = check_w(w)
    n = np.asarray(n, dtype=np.float64)
    if not np.all(np.isfinite(n) & (n > 0)):
        bad = float(n[~(np.isfinite(n) & (n > 0))].ravel()[0])
        raise ValueError(
            "spatial frequency n must be finite and > 0 [cycles/m] (the PSD is unbounded at n = 0), "
            f"got {bad!r}"
        )
    return g * (n / N0) ** (-w)


def coherence(n: ArrayLike, track: float) -> NDArray[np.float64]:
    """Coherency of two parallel tracks of an isotropic w = 2 road, ``γ(n) = 2πnL·K₁(2πnL)``.

    Parameters
    ----------
    n : array_like
        Spatial frequencies [cycles/m], finite; γ is even in n and ``γ(0) = 1``.
    track : float
        Track distance L [m], finite and > 0.

    Returns
    -------
    ndarray
        γ(n) in [0, 1], real (the isotropic model has no phase), shape of ``n``. The magnitude-squared
        coherence of the two tracks is γ².
    """
    L = check_positive("track", track, "m")
    n = np.asarray(n, dtype=np.float64)
    if not np.all(np.isfinite(n)):
        bad = float(n[~np.isfinite(n)].ravel()[0])
        raise ValueError(f"spatial frequency n must be finite [cycles/m], got {bad!r}")
    x = 2.0 * np.pi * L * np.abs(n)
    # x·K1(x) → 1 as x → 0, but K1(0) = inf: evaluate K1 only where x > 0.
    safe = np.where(x > 0, x, 1.0)
    return np.where(x > 0, safe * k1(safe), 1.0)


def validate_band(band: Any) -> tuple[float, float]:
    """Check a spatial-frequency band ``(lo, hi)`` [cycles/m] and return it as floats.

    Raises ``ValueError`` unless ``band`` is a pair of finite numbers with ``0 < lo < hi``; the message
    names the offending value and the rule.
    """
    try:
        lo_raw, hi_raw = band
    except (TypeError, ValueError):
        raise ValueError(f"band must be a pair (lo, hi) [cycles/m] with 0 < lo < hi, got {band!r}") from None
    lo = _real("band lower edge", lo_raw, "cycles/m")
    hi = _real("band upper edge", hi_raw, "cycles/m")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"band edges must be finite [cycles/m] with 0 < lo < hi, got {band!r}")
    if lo <= 0:
        raise ValueError(f"band lower edge must be > 0 [cycles/m] (need 0 < lo < hi), got band {band!r}")
    if lo == hi:
        raise ValueError(f"band is empty: lo == hi == {lo!r} [cycles/m]; need 0 < lo < hi")
    if lo > hi:
        raise ValueError(f"band is inverted: lo = {lo!r} > hi = {hi!r} [cycles/m]; need 0 < lo < hi")
    return lo, hi


def check_dx(dx: Any, band: tuple[float, float]) -> float:
    """Check a sample spacing ``dx`` [m] against a validated band: finite, > 0, ``< 1/(2·hi)`` (Nyquist)."""
    dx = check_positive("dx", dx, "m")
    dx_max = 1.0 / (2.0 * band[1])
    if dx >= dx_max:
        raise ValueError(
            f"dx = {dx!r} m is too coarse for the band's upper edge {band[1]!r} cycles/m: need 0 < dx < "
            f"1/(2·{band[1]!r}) = {dx_max:.6g} m"
        )
    return dx


def check_count(name: str, value: Any, minimum: int = 1) -> int:
    """An integer ``>= minimum`` (bools rejected), else ``ValueError`` naming it and the range."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_synthesis_args(
    gd_n0: Any, n_points: Any, dx: Any, band: Any, n_records: Any, n_tracks: Any, track: Any
) -> tuple[float, int, float, tuple[float, float], int, int, float]:
    """Validated ``(gd, n_points, dx, band, n_records, n_tracks, track)`` shared by the road synthesisers."""
    gd = as_gd_n0(gd_n0)
    n_points = check_count("n_points", n_points, 2)
    band = validate_band(band)
    dx = check_dx(dx, band)
    n_records = check_count("n_records", n_records)
    if isinstance(n_tracks, bool) or n_tracks not in (1, 2):
        raise ValueError(f"n_tracks must be 1 (left) or 2 (left, right), got {n_tracks!r}")
    return gd, n_points, dx, band, n_records, n_tracks, check_positive("track", track, "m")


def check_rng(rng: Any) -> np.random.Generator:
    """The ``np.random.Generator`` all randomness comes from; anything else raises ``TypeError``."""
    if not isinstance(rng, np.random.Generator):
        raise InputTypeError(
            "rng must be a numpy.random.Generator (e.g. numpy.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    return rng


def psd_integral(lo: NDArray[np.float64] | float, hi: NDArray[np.float64] | float, gd: float, w: float):
    """``∫_lo^hi Gd(n0)(n/n0)^−w dn`` [m²] in closed form (elementwise; 0 where ``hi <= lo``).

    For w = 2 this is ``Gd(n0)·n0²·(1/lo − 1/hi)``.
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    ok = hi > lo
    a = np.where(ok, lo, 1.0)
    b = np.where(ok, hi, 1.0)
    if w == 1.0:
        val = gd * N0 * np.log(b / a)
    else:
        val = gd * N0**w * (b ** (1.0 - w) - a ** (1.0 - w)) / (1.0 - w)
    return np.where(ok, val, 0.0)
