"""Measured road profiles: reading distance/elevation files, and a right track coherent with a measured left one.

A longitudinal profile measurement (a profilometer run, e.g. for IRI) gives one track: elevation against
distance. A car needs two. The right track is synthesised from the measured left one in the frequency domain,
the same way the random roads mix their tracks:

    R(n) = γ(n)·L(n) + √(1 − γ(n)²)·I(n),

with ``L`` the DFT of the left track (its linear trend removed, then extended by its mirror image so that the
periodic transform has no jump at the ends), γ the isotropic-surface coherence of the two tracks
(:func:`road_env.road.coherence`, track width ``track``) and ``I`` an independent track with the left track's
PSD and uniformly random phases, ``|I(n)|² = G_L(n)·(record length)/2`` with ``G_L`` the left track's Welch
estimate (:func:`road_env.road.estimate_psd`: the raw transform of a finite record leaks its strong long waves
into the short ones, which random phases would turn into real short-wave roughness). So the right track has the
left's spectrum, and the two have the coherence γ² of an isotropic road; at long wavelengths (γ → 1) the right
track follows the left, at short ones it is independent. The removed linear trend (the grade) is added back; the
right track is the first half of the synthesised mirror-extended record. The left track is the measurement,
unchanged.
"""

from __future__ import annotations

import math
import os
import re

import numpy as np
from numpy.typing import NDArray

from .iso8608 import check_positive, check_rng, coherence
from .psd import estimate_psd

__all__ = ["LENGTH_UNITS", "coherent_right_track", "read_profile_columns"]

#: Largest accepted deviation of a file's distance steps from uniform, relative to the mean step.
SPACING_TOLERANCE = 1e-6


#: Length units a profile file's header may name for a column, in metres per unit.
LENGTH_UNITS: dict[str, float] = {
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
    "mm": 1e-3,
    "millimeter": 1e-3,
    "millimeters": 1e-3,
    "millimetre": 1e-3,
    "millimetres": 1e-3,
    "cm": 1e-2,
    "km": 1e3,
}


def _header_scales(line: str) -> tuple[float, float]:
    """Metres per unit of the (distance, elevation) columns named in a header line (1 where none is named)."""
    text = line.split("#", 1)[0].strip()
    for sep in (",", ";", "\t"):
        if sep in text:
            labels = [f for f in text.split(sep) if f.strip()]
            break
    else:
        labels = text.split()

    def units(label: str) -> list[float]:
        return [LENGTH_UNITS[w.lower()] for w in re.split(r"[^A-Za-z]+", label) if w.lower() in LENGTH_UNITS]

    if len(labels) != 2:  # e.g. "x [m] z [mm]" split on spaces: the units in order, if there are two
        found = units(text)
        return (found[0], found[1]) if len(found) == 2 else (1.0, 1.0)
    scales = [(units(label) or [1.0])[-1] for label in labels]
    return scales[0], scales[1]


def _decimals(field: str) -> int:
    """Digits after the decimal point of a number as printed (0 for exponent forms)."""
    if "e" in field.lower() or "." not in field:
        return 0
    return len(field.split(".", 1)[1])


def read_profile_columns(path: str | os.PathLike[str]) -> tuple[NDArray[np.float64], float, float]:
    """Elevations [m], spacing [m] and start distance [m] of a two-column distance/elevation text or CSV file.

    Columns are separated by whitespace, commas or semicolons; lines starting with ``#`` and one header line of
    non-numbers are skipped. Values are in metres unless the header names a unit of :data:`LENGTH_UNITS` for
    the column (``elevation_mm``, ``Elevation (mm)``, ``distance [km]``), which is converted. Distances must
    increase uniformly: each step equal to the mean within 1e-6 relative, or within the last printed decimal of
    the distances (a 1/3 m grid printed as 0.333, 0.667, 1.000 is uniform).

    Raises
    ------
    ValueError
        For a missing or unreadable file, a wrong number of columns, non-numbers, fewer than 2 rows, or
        non-uniform, non-increasing distances; the message names the file, the line and the problem.
    """
    name = os.fspath(path)
    if not os.path.isfile(name):
        raise ValueError(f"road profile file {name!r} does not exist")
    rows: list[list[float]] = []
    lines: list[int] = []
    scale = (1.0, 1.0)
    decimals = 0
    with open(name, encoding="utf-8", errors="replace") as fh:
        for number, line in enumerate(fh, 1):
            text = line.split("#", 1)[0].replace(",", " ").replace(";", " ").strip()
            if not text:
                continue
            fields = text.split()
            try:
                values = [float(f) for f in fields]
            except ValueError:
                if not rows and number <= 2:
                    scale = _header_scales(line)
                    continue  # a header line
                raise ValueError(
                    f"{name}:{number}: expected two numbers (distance, elevation), got {line!r}"
                ) from None
            if len(values) != 2:
                raise ValueError(
                    f"{name}:{number}: expected two columns (distance [m], elevation [m]), got {len(values)}"
                )
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"{name}:{number}: not a finite number (NaN or inf) in {line.strip()!r}")
            rows.append(values)
            lines.append(number)
            decimals = max(decimals, _decimals(fields[0]))
    if len(rows) < 2:
        raise ValueError(f"road profile file {name!r} needs at least 2 rows of distance, elevation")
    data = np.array(rows) * np.array(scale)
    step = np.diff(data[:, 0])
    dx = float(step.mean())
    printed = 10.0**-decimals * scale[0] if decimals else 0.0  # the last printed decimal of a distance [m]
    tolerance = max(SPACING_TOLERANCE * abs(dx), 1.01 * printed)
    if not (dx > 0 and np.all(np.abs(step - dx) <= tolerance)):
        bad = int(np.flatnonzero(~(np.abs(step - dx) <= tolerance))[0]) if dx > 0 else int(np.argmin(step))
        raise ValueError(
            f"{name}:{lines[bad + 1]}: distances must increase in equal steps; the distance {data[bad + 1, 0]:.6g} m "
            f"follows {data[bad, 0]:.6g} m (a step of {step[bad]:.6g} m against a mean of {dx:.6g} m); "
            "resample the profile to a uniform grid"
        )
    return data[:, 1].copy(), dx, float(data[0, 0])


def coherent_right_track(
    left: NDArray[np.float64], dx: float, track: float, rng: np.random.Generator, n_records: int = 1
) -> NDArray[np.float64]:
    """Right tracks (n_records, N) [m] coherent with the measured ``left`` track (N,) [m] (module docstring).

    Parameters
    ----------
    left : ndarray, shape (N,)
        Left-track elevations [m] on a uniform grid of spacing ``dx`` [m].
    track : float
        Distance between the tracks [m].
    rng : numpy.random.Generator
        Source of the random phases: ``n_records × (N + 1)`` uniforms, record by record.
    """
    left = np.asarray(left, dtype=np.float64)
    if left.ndim != 1 or left.size < 4:
        raise ValueError(f"left track must be 1-D with at least 4 samples, got shape {left.shape}")
    dx = check_positive("dx", dx, "m")
    track = check_positive("track", track, "m")
    rng = check_rng(rng)
    n = left.size
    s = np.arange(n) * dx
    trend = np.polyval(np.polyfit(s, left, 1), s)
    detrended = left - trend
    L = np.fft.rfft(np.concatenate([detrended, detrended[::-1]]))  # even extension: no jump at the seam
    freq = np.arange(L.size) / (2 * n * dx)
    g = coherence(freq, track)
    # |I| from the left's Welch PSD, not its raw transform: the record's own transform carries the leakage of
    # its long waves into the short ones, which random phases would turn into real short-wave roughness.
    f_w, G = estimate_psd(detrended, dx)
    amp = np.sqrt(np.interp(freq, f_w, G) * n / dx)  # |X_k|² = G(f_k)·M/(2 dx) for M = 2n samples
    phase = rng.random((n_records, L.size)) * (2.0 * math.pi)
    independent = amp * np.exp(1j * phase)
    independent[:, -1] = amp[-1] * np.sign(np.cos(phase[:, -1]))  # the Nyquist bin of a real signal is real
    independent[:, 0] = 0.0  # the mean of the detrended track
    right = np.fft.irfft(g * L + np.sqrt(1.0 - g * g) * independent, n=2 * n, axis=-1)[:, :n]
    return right + trend
