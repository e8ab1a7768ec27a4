"""Random ISO 8608 roads under the wheels of a car at constant speed, sampled at its time steps ``t_k = k·dt``.

Method
------
The same Gaussian FFT synthesis as :func:`road_env.road.synthesize_elevations`, but on the grid the car samples
the road on, spacing ``dx = v·dt``, so no distance grid and no interpolation are needed. On an FFT of ``N``
samples, bin ``k`` (spatial frequency ``k/(N·dx)``) gets the ISO power of its cell inside the band, a standard
complex Gaussian coefficient (:mod:`road_env.road.gaussian`), and the right track is
``γ(n)·left + √(1 − γ²)·independent`` with the isotropic coherence γ (:func:`road_env.road.coherence`). The rear
wheels see the front road ``wheelbase/v`` later: an exact fractional delay ``exp(−2πi k D/N)``, ``D =
wheelbase/dx`` samples, applied in the frequency domain. Content above the sampling Nyquist frequency
``1/(2 dx)`` cannot be represented at that ``dt`` and is left out; the Nyquist bin itself gets no power (so the
fractional delay stays exact).

The FFT length is ``N = next_fast_len(max(n_samples + ⌈D⌉ + 2, ⌈2/(lo·dx)⌉))`` for the slowest speed of a call:
the synthesised road is periodic with a period of at least the record plus the wheelbase and two of the band's
longest wavelengths.

Measured profiles (:class:`~road_env.road.RoadProfile`, e.g. from :meth:`RoadProfile.from_file`) are driven by
:func:`profile_wheel_roads`: the left track is the measurement, the right one a coherent synthesis
(:mod:`road_env.road.measured`), read at the wheels' positions.

Random numbers: record r draws ``n_tracks × n_in × 2`` uniforms (``n_in`` in-band bins; tracks, bins and the
uniform pair in C order) from its generator; a single generator serves the records in order. So a record's road
depends only on its generator state, its speed and class, and the FFT length — never on which other records are
synthesised with it. The arithmetic is elementwise over records and each ``irfft`` row is transformed on its own,
so the same draws give bit-identical roads batched or one at a time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Protocol

import numpy as np
import scipy.fft
from numpy.typing import NDArray

from road_env.validation import m_s_to_kmh

from .gaussian import polar_parts
from .iso8608 import DEFAULT_BAND, W, coherence, psd_integral, validate_band
from .measured import coherent_right_track
from .profile import RoadProfile, interp_uniform
from .psd import fit_class

__all__ = [
    "SpeedPlan",
    "WheelGeometry",
    "corner_roads",
    "draw_uniforms",
    "grouped_uniforms",
    "profile_fit",
    "profile_wheel_roads",
    "road_spectra",
    "speed_plan",
    "track_coefficients",
]


class _SpectraBuffer(Protocol):
    """What :func:`road_spectra` needs of a work set (:class:`~road_env.road.synthesis_work.SynthesisWork`)."""

    spectra: NDArray[np.complex128]


@dataclass(frozen=True)
class WheelGeometry:
    """Where the wheels run: the track (0 left, 1 right) and axle (rear or not) of each corner; distances [m]."""

    corner_track: tuple[int, ...]
    corner_rear: tuple[bool, ...]
    wheelbase: float
    track: float

    @classmethod
    def of(cls, model: Any) -> WheelGeometry:
        """The geometry of a :class:`road_env.vehicle.SecondOrderModel` (two tracks for the full car only)."""
        return cls(
            tuple(int(r) for r in model.is_right),
            tuple(bool(r) for r in model.is_rear),
            float(model.wheelbase),
            float(model.track),
        )

    def __post_init__(self) -> None:
        nt = 1 + max(self.corner_track)
        if any(self.corner_rear[:nt]) or self.corner_track[:nt] != tuple(range(nt)):
            raise ValueError(
                f"corners must start with the front wheel of each track in track order, got tracks "
                f"{self.corner_track} and rear flags {self.corner_rear}"
            )

    @property
    def n_corners(self) -> int:
        """Number of wheels."""
        return len(self.corner_track)

    @property
    def n_tracks(self) -> int:
        """Number of road tracks (2 if any wheel runs on the right track, else 1)."""
        return 1 + max(self.corner_track)

    def fft_length(self, n_samples: int, dxs: NDArray[np.float64], band: tuple[float, float]) -> int:
        """The FFT length for a call synthesising ``n_samples`` at spacings ``dxs`` [m] (module docstring)."""
        dxs = np.asarray(dxs, float)
        delay = self.wheelbase / dxs.min() if any(self.corner_rear) else 0.0
        need = max(n_samples + math.ceil(delay) + 2, math.ceil(2.0 / (band[0] * dxs.min())))
        return scipy.fft.next_fast_len(need, real=True)


@dataclass(frozen=True, eq=False)
class SpeedPlan:
    """What the synthesis at one spacing ``dx`` [m] and FFT length needs: in-band bins ``k0 <= k < k1``, the
    variance of each part of a bin coefficient for Gd(n0) = 1 m³ (``var``), the coherence ``gamma`` and its
    complement ``rho`` = √(1 − γ²), the rear-axle delay factor ``shift`` and ``std32`` = √var in float32 (all
    (n_in,))."""

    dx: float
    n_fft: int
    k0: int
    k1: int
    var: NDArray[np.float64]
    gamma: NDArray[np.float64]
    rho: NDArray[np.float64]
    shift: NDArray[np.complex128]
    std32: NDArray[np.float32]

    @property
    def n_in(self) -> int:
        """Number of in-band bins (each draws one uniform pair per track)."""
        return self.k1 - self.k0

    @property
    def n_bins(self) -> int:
        """``rfft`` bins, ``n_fft // 2 + 1``."""
        return self.n_fft // 2 + 1


@lru_cache(maxsize=256)
def speed_plan(
    geometry: WheelGeometry, dx: float, n_fft: int, band: tuple[float, float] = DEFAULT_BAND
) -> SpeedPlan:
    """The cached :class:`SpeedPlan` of a geometry at spacing ``dx`` [m] with ``n_fft`` samples."""
    lo, hi = validate_band(band)
    k = np.arange(n_fft // 2 + 1)
    dn = 1.0 / (n_fft * dx)
    power = psd_integral(np.maximum((k - 0.5) * dn, lo), np.minimum((k + 0.5) * dn, hi), 1.0, W)
    power[-1] = 0.0  # no power in the (real-only) Nyquist bin, so fractional delays stay exact
    inband = np.flatnonzero(power > 0)
    if inband.size == 0:
        raise ValueError(
            f"no FFT bin of spacing {dn:.4g} cycles/m falls inside the band {band} at dx = {dx:.4g} m; "
            "lower the speed or the time step"
        )
    k0, k1 = int(inband[0]), int(inband[-1]) + 1
    kk = k[k0:k1]
    gamma = coherence(kk * dn, geometry.track) if geometry.n_tracks == 2 else np.ones(kk.size)
    shift = np.exp(-2j * np.pi * kk * (geometry.wheelbase / dx / n_fft))
    for a in (gamma, shift):
        a.setflags(write=False)
    var = (0.5 * n_fft) ** 2 * power[k0:k1]  # irfft scaling: an interior bin (N/2)·√P·(a + ib) has variance P
    rho = np.sqrt(1.0 - gamma * gamma)
    return SpeedPlan(dx, n_fft, k0, k1, var, gamma, rho, shift, np.sqrt(var).astype(np.float32))


def draw_uniforms(
    rng: np.random.Generator | Sequence[np.random.Generator], plan: SpeedPlan, n_tracks: int, n_records: int
) -> NDArray[np.float64]:
    """The uniforms (n_records, n_tracks, n_in, 2) of ``n_records`` records: from one generator in record order,
    or record r from ``rng[r]``."""
    shape = (n_tracks, plan.n_in, 2)
    if isinstance(rng, np.random.Generator):
        return rng.random((n_records, *shape))
    out = np.empty((n_records, *shape))
    for r, g in enumerate(rng):
        g.random(out=out[r])
    return out


def road_spectra(
    geometry: WheelGeometry,
    plan: SpeedPlan,
    u: NDArray[np.float64],
    gd: NDArray[np.float64],
    out: NDArray[np.complex128] | None = None,
    work: _SpectraBuffer | None = None,
) -> NDArray[np.complex128]:
    """``rfft`` half spectra (n, n_c, n_bins) of the road under each corner from uniforms ``u`` (n, n_tracks,
    n_in, 2) and Gd(n0) ``gd`` (n,) [m³]; zero outside the in-band bins (into ``out`` if given, else into
    ``work.spectra`` if ``work`` is given; ``work``, a :class:`~road_env.road.synthesis_work.SynthesisWork`,
    also holds the intermediate arrays).

    Each track's bin coefficients (the left track's own, the right one mixed with the left by the coherence)
    are formed in float32 (random numbers: their rounding is immaterial) and stored, as float64, in the spectra
    of the front corners; the rear corners get them delayed by ``wheelbase/v`` (exactly, in float64).
    """
    n, nt = u.shape[0], geometry.n_tracks
    if out is None and work is not None:
        out = work.spectra[:n]
    if out is None:
        out = np.zeros((n, geometry.n_corners, plan.n_bins), dtype=np.complex128)
    else:
        out[:, :, : plan.k0] = 0.0
        out[:, :, plan.k1 :] = 0.0
    polar_work = None if work is None else work.polar(plan, n)
    re, im = polar_parts(u, plan.std32, polar_work)  # (n, n_tracks, n_in), for Gd(n0) = 1 m³
    root_gd = np.sqrt(np.asarray(gd, np.float32))[:, None, None]
    re *= root_gd
    im *= root_gd
    if nt == 2:
        g, r = plan.gamma.astype(np.float32), plan.rho.astype(np.float32)
        mix = np.empty((n, plan.n_in), dtype=np.float32) if work is None else work.mix(plan, n)
        for part in (re, im):
            part[:, 1] *= r
            np.multiply(g, part[:, 0], out=mix)
            part[:, 1] += mix
    coef = track_coefficients(out, geometry, plan)
    coef.real, coef.imag = re, im
    for c, (t, rear) in enumerate(zip(geometry.corner_track, geometry.corner_rear, strict=True)):
        if rear:
            np.multiply(coef[:, t], plan.shift, out=out[:, c, plan.k0 : plan.k1])
    return out


def track_coefficients(
    spectra: NDArray[np.complex128], geometry: WheelGeometry, plan: SpeedPlan
) -> NDArray[np.complex128]:
    """The in-band coefficients (n, n_tracks, n_in) of each track: a view of its front corner's spectrum."""
    return spectra[:, : geometry.n_tracks, plan.k0 : plan.k1]


def corner_roads(spectra: NDArray[np.complex128], n_fft: int, out: NDArray[np.float64] | None = None):
    """Road samples (n, n_c, n_fft) [m] of half spectra (n, n_c, n_bins), one ``irfft`` per row (into ``out``)."""
    return np.fft.irfft(spectra, n=n_fft, axis=-1, out=out)


def grouped_uniforms(
    geometry: WheelGeometry,
    dxs: NDArray[np.float64],
    n_fft: int,
    rng: np.random.Generator | Sequence[np.random.Generator],
    band: tuple[float, float] = DEFAULT_BAND,
) -> list[tuple[NDArray[np.intp], SpeedPlan, NDArray[np.float64]]]:
    """The uniforms of records with spacings ``dxs`` (n,) [m], grouped by spacing: ``[(record indices, plan,
    uniforms (len(indices), n_tracks, n_in, 2)), ...]``.

    Drawn record by record in record order (module docstring), from ``rng`` or from ``rng[r]``; a single
    generator and a single spacing take one call.
    """
    dxs = np.asarray(dxs, float)
    n, n_tracks = dxs.size, geometry.n_tracks
    single = isinstance(rng, np.random.Generator)
    if not single and len(rng) != n:
        raise ValueError(f"need one generator per record ({n}), got {len(rng)}")
    uniq, inverse = np.unique(dxs, return_inverse=True)
    plans = [speed_plan(geometry, float(d), n_fft, band) for d in uniq]
    members = [np.flatnonzero(inverse == g) for g in range(uniq.size)]
    if single and uniq.size == 1:
        return [(members[0], plans[0], draw_uniforms(rng, plans[0], n_tracks, n))]
    uniforms = [np.empty((m.size, n_tracks, p.n_in, 2)) for m, p in zip(members, plans, strict=True)]
    slot = np.empty(n, dtype=np.intp)
    for m in members:
        slot[m] = np.arange(m.size)
    for r in range(n):
        (rng if single else rng[r]).random(out=uniforms[inverse[r]][slot[r]])
    return list(zip(members, plans, uniforms, strict=True))


def profile_fit(profile: RoadProfile, band: tuple[float, float] = DEFAULT_BAND) -> tuple[str, float]:
    """ISO 8608 class and Gd(n0) [m³] fitted to a profile's left track with its linear trend removed."""
    left = profile.elevation[0]
    s = np.arange(left.size) * profile.dx
    return fit_class(left - np.polyval(np.polyfit(s, left, 1), s), profile.dx, band)


def profile_wheel_roads(
    profile: RoadProfile,
    geometry: WheelGeometry,
    speeds: NDArray[np.float64],
    n_samples: int,
    dt: float,
    rng: np.random.Generator | Sequence[np.random.Generator],
) -> NDArray[np.float64]:
    """Road under each corner (n, n_c, n_samples) [m] of cars driving ``profile`` at ``speeds`` (n,) [m/s].

    The left track is the profile's; a two-track car gets a right track per record from
    :func:`coherent_right_track` (record r from ``rng[r]``, or from one generator in record order), unless the
    profile has its own. At t = 0 the rear axle is at the profile's start; the road between the profile's
    samples is read by linear interpolation (:meth:`RoadProfile.wheel_inputs`).

    Raises
    ------
    ValueError
        If a record would drive past the profile's end (the message gives both lengths).
    """
    speeds = np.asarray(speeds, float)
    need = geometry.wheelbase + speeds.max() * dt * (n_samples - 1)
    if need > profile.length * (1 + 1e-12):
        raise ValueError(
            f"the road profile is {profile.length:.6g} m long, but {n_samples - 1} steps of {dt:g} s at "
            f"{m_s_to_kmh(speeds.max()):.6g} km/h plus the wheelbase {geometry.wheelbase:g} m need {need:.6g} m; "
            "shorten duration_s or lower the speed"
        )
    left = profile.elevation[0]
    n = speeds.size
    if geometry.n_tracks == 1 or profile.n_tracks == 2:
        tracks = np.broadcast_to(profile.elevation[: geometry.n_tracks], (n, geometry.n_tracks, left.size))
    else:
        if isinstance(rng, np.random.Generator):
            right = coherent_right_track(left, profile.dx, profile.track, rng, n)
        else:
            right = np.vstack([coherent_right_track(left, profile.dx, profile.track, g) for g in rng])
        tracks = np.stack([np.broadcast_to(left, right.shape), right], axis=1)
    out = np.empty((n, geometry.n_corners, n_samples))
    s_front = profile.start + geometry.wheelbase + speeds[:, None] * dt * np.arange(n_samples)
    for c, (t, rear) in enumerate(zip(geometry.corner_track, geometry.corner_rear, strict=True)):
        s = s_front - geometry.wheelbase if rear else s_front
        out[:, c] = interp_uniform(tracks[:, t, None, :], profile.start, profile.dx, s)
    return out
