"""Road roughness Gd(n0) straight from the body-acceleration spectra, through the car's transfer function.

For a linear car on an ISO 8608 road (w = 2) the expected one-sided PSD of channel ``c`` is proportional to
``Gd(n0)``::

    E[S_c(f)] = Gd(n0) · P_c(f; v),      P_c = [H(f) · S₁(f; v) · H(f)ᴴ]_cc

with ``H`` the response from the left/right tracks at the front axle to the channels (rear wheels delayed by
wheelbase / v; :func:`road_env.spectral.track_response`) and ``S₁`` the track cross-spectrum of a unit-Gd(n0)
road (ISO PSD seen at speed ``v``, left/right coherency; :func:`road_env.spectral.track_cross_spectrum`). So
every periodogram bin gives an unbiased estimate ``S_c(f) / P_c(f)`` of ``Gd(n0)``, and their plain mean over
bins, channels and windows is unbiased too. (A least-squares fit of log S, the project's ``fit_gd_n0``, is biased
low by the log of a χ² variable; the mean of ratios is not. The ratio of sums ``ΣS / ΣP`` reads 2 % low on held-out
simulated logs, the mean of ratios 0.1 %.)

Windows: Hann-windowed periodograms of ``nperseg`` samples, half overlapping, each lying entirely inside the
usable samples (a mask removes manoeuvres and gaps), each with the mean speed over the window for ``P``. Bins
between ``band_hz`` (default 1–8 Hz, where body accelerations carry the road well above sensor noise and the
linear model holds) whose spatial frequency ``f / v`` lies inside the road model's band are used.

The measured quantity is the roughness *the nominal car's model explains*: a real car whose transfer function
differs from the model's biases it (see ``docs/roughness.md`` for the ±20 % mismatch figures).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.signal

from road_env.road import DEFAULT_BAND
from road_env.spectral import track_cross_spectrum, track_response
from road_env.vehicle import FullCarParams, build_model, state_space

__all__ = [
    "ACCELERATION_CHANNELS",
    "LevelWindows",
    "expected_periodogram",
    "level_ratio",
    "level_windows",
    "unit_channel_psd",
    "usable_windows",
]

#: Channels the fit can use.
ACCELERATION_CHANNELS = ("heave_acc", "roll_acc", "pitch_acc")


def unit_channel_psd(
    channels: Sequence[str],
    speed: float,
    f: np.ndarray,
    vehicle: FullCarParams | None = None,
    road_band: tuple[float, float] = DEFAULT_BAND,
    road_sample_dt: float | None = None,
) -> np.ndarray:
    """``P_c(f; v)``: the auto-PSD of each channel on a road of Gd(n0) = 1 m³, shape (n_f, n_channels).

    Units: channel unit² / Hz per m³. Zero where ``f / speed`` is outside ``road_band`` [cycles/m].
    ``road_sample_dt`` [s]: the road reaches the car as a linear interpolation between samples that far apart
    in time, as in ``road_env.simulate`` (its power is then ``sinc²(f·dt)`` lower: 2 % at 8 Hz for 0.01 s);
    None for a real, continuous road.
    """
    car = build_model("full", vehicle)
    ss = state_space(car, tuple(channels))
    f = np.asarray(f, float)
    H = track_response(ss, f, speed)  # (n_f, n_ch, 2)
    S = track_cross_spectrum(f, 1.0, speed, 2, car.track, road_band)  # (n_f, 2, 2)
    P = np.einsum("fyt,fts,fys->fy", H, S, H.conj()).real
    return P if road_sample_dt is None else P * np.sinc(f * road_sample_dt)[:, None] ** 2


_OVERSAMPLE = 8  # kernel points per periodogram bin
_HALF_WIDTH_BINS = 4  # the Hann kernel is summed over ±4 bins (99.99 % of its power)


def expected_periodogram(
    channels: Sequence[str],
    speed: float,
    f: np.ndarray,
    n_window: int,
    dt: float,
    vehicle: FullCarParams | None = None,
    road_band: tuple[float, float] = DEFAULT_BAND,
    road_sample_dt: float | None = None,
) -> np.ndarray:
    """The expectation of a Hann-windowed periodogram of ``n_window`` samples on a unit-Gd(n0) road, (n_f, n_ch).

    A periodogram does not sample the PSD ``P`` at its bins but averages it through the window's spectral
    kernel ``|W(f)|²``: ``E[S(f_k)] = ∫ P(f) |W(f − f_k)|² df``. Where ``P`` bends (the body and wheel-hop
    resonances, the wheelbase filter's dips) the two differ by a few per cent for a 5 s window; dividing by this
    expectation instead of ``P`` keeps the level unbiased for any window length. The kernel is the zero-padded
    FFT of the Hann window, ``_OVERSAMPLE`` points per bin over ±``_HALF_WIDTH_BINS`` bins, normalised to sum 1.
    """
    f = np.asarray(f, float)
    k = np.arange(-_HALF_WIDTH_BINS * _OVERSAMPLE, _HALF_WIDTH_BINS * _OVERSAMPLE + 1)
    kernel = _hann_kernel(n_window)[k % (n_window * _OVERSAMPLE)]
    kernel = kernel / kernel.sum()
    step = 1.0 / (_OVERSAMPLE * n_window * dt)
    # Bins and kernel offsets share the grid step/oversample: evaluate P once per distinct grid point.
    idx = np.rint(f / step).astype(int)[:, None] + k[None, :]
    uniq, inverse = np.unique(
        np.abs(idx), return_inverse=True
    )  # negative frequencies fold onto positive ones
    P = _cached_psd(
        tuple(channels),
        round(float(speed), 3),
        tuple(np.maximum(uniq, 1) * step),
        vehicle,
        tuple(road_band),
        road_sample_dt,
    )
    return np.einsum("fk,fkc->fc", np.broadcast_to(kernel, idx.shape), P[inverse.reshape(idx.shape)])


@functools.lru_cache(maxsize=16)
def _hann_kernel(n_window: int) -> np.ndarray:
    return np.abs(np.fft.fft(scipy.signal.get_window("hann", n_window), n_window * _OVERSAMPLE)) ** 2


@functools.lru_cache(maxsize=256)
def _cached_psd(channels, speed, f, vehicle, road_band, road_sample_dt) -> np.ndarray:
    """:func:`unit_channel_psd` memoised: a log at constant speed asks for the same grid in every window."""
    return unit_channel_psd(channels, speed, np.asarray(f), vehicle, road_band, road_sample_dt)


def level_ratio(S: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``S / P`` elementwise, NaN where ``P`` is outside the road band (0) or below 10⁻³ of its maximum along
    the last axis (the near-zeros of the wheelbase filter, where noise would dominate the ratio)."""
    ok = np.greater(P, P.max(axis=-1, keepdims=True) * 1e-3)
    return np.where(ok, S / np.where(ok, P, 1.0), np.nan)


def usable_windows(mask: np.ndarray, nperseg: int, hop: int) -> list[int]:
    """Start indices of windows of ``nperseg`` samples, ``hop`` apart within each run of True in ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = []
    for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
        starts.extend(range(int(a), int(b) - nperseg + 1, hop))
    return starts


@dataclass(frozen=True, eq=False)
class LevelWindows:
    """Per-window, per-bin level estimates ``S/P`` [m³].

    ``starts`` (n_w,) window start samples, ``speed`` (n_w,) mean speed per window [m/s], ``f`` (n_b,) the bins
    [Hz], ``ratio`` (n_w, n_ch, n_b) with NaN where a bin's spatial frequency is outside the road band at that
    window's speed, ``channels`` their names, ``nperseg`` and ``dt`` [s].
    """

    starts: np.ndarray
    speed: np.ndarray
    f: np.ndarray
    ratio: np.ndarray
    channels: tuple[str, ...]
    nperseg: int
    dt: float

    def gd(self, windows: np.ndarray | slice | None = None) -> float:
        """Mean level [m³] over the selected windows (all by default), channels and bins."""
        r = self.ratio if windows is None else self.ratio[windows]
        return float(np.nanmean(r))

    def window_levels(self) -> np.ndarray:
        """(n_w,) mean level per window [m³]."""
        return np.nanmean(self.ratio, axis=(1, 2))


def level_windows(
    u: np.ndarray,
    speed: np.ndarray,
    channels: Sequence[str],
    dt: float,
    *,
    usable: np.ndarray | None = None,
    band_hz: tuple[float, float] = (1.0, 8.0),
    nperseg: int = 1024,
    vehicle: FullCarParams | None = None,
    road_band: tuple[float, float] = DEFAULT_BAND,
    road_sample_dt: float | None = None,
) -> LevelWindows:
    """Periodogram level ratios ``S_c/P_c`` in every usable window (see the module docstring).

    Parameters
    ----------
    u : ndarray (T, n_ch)
        Channels in SI units (:data:`ACCELERATION_CHANNELS`), sampled every ``dt`` [s].
    speed : ndarray (T,)
        Speed [m/s], > 0 where usable.
    channels : sequence of str
        Names of the columns of ``u``.
    usable : ndarray of bool (T,), optional
        Samples that may be used (default all).
    band_hz : (lo, hi)
        Temporal band of the fit [Hz].
    nperseg : int
        Window length [samples].
    vehicle : FullCarParams, optional
        The car (default: the paper's).
    road_band : (lo, hi)
        Spatial band of the road model [cycles/m].
    road_sample_dt : float, optional
        See :func:`unit_channel_psd` (simulated roads only).

    Raises
    ------
    ValueError
        Unknown channels, shape mismatches, or no usable window.
    """
    channels = tuple(channels)
    bad = [c for c in channels if c not in ACCELERATION_CHANNELS]
    if bad or not channels:
        raise ValueError(f"channels must be some of {ACCELERATION_CHANNELS}, got {list(channels)}")
    u = np.asarray(u, float)
    speed = np.asarray(speed, float)
    if u.ndim != 2 or u.shape[1] != len(channels) or speed.shape != (u.shape[0],):
        raise ValueError(f"u must be (T, {len(channels)}) and speed (T,), got {u.shape} and {speed.shape}")
    mask = np.ones(u.shape[0], bool) if usable is None else np.asarray(usable, bool)
    mask = mask & np.isfinite(speed) & (speed > 0) & np.all(np.isfinite(u), axis=1)
    starts = usable_windows(mask, nperseg, nperseg // 2)
    if not starts:
        raise ValueError(
            f"no usable window of {nperseg * dt:g} s (the roughness fit needs stretches at least that long "
            f"without masked samples); {int(mask.sum())} of {mask.size} samples are usable"
        )
    f = np.fft.rfftfreq(nperseg, dt)
    sel = (f >= band_hz[0]) & (f <= band_hz[1])
    f = f[sel]
    segs = np.stack([u[s : s + nperseg] for s in starts])  # (n_w, nperseg, n_ch)
    _, S = scipy.signal.periodogram(segs, fs=1.0 / dt, window="hann", detrend="constant", axis=1)
    S = np.moveaxis(S[:, sel, :], 1, 2)  # (n_w, n_ch, n_b)
    v = np.array([speed[s : s + nperseg].mean() for s in starts])
    ratio = np.stack(
        [
            level_ratio(
                S[i],
                expected_periodogram(
                    channels, float(vi), f, nperseg, dt, vehicle, road_band, road_sample_dt
                ).T,
            )
            for i, vi in enumerate(v)
        ]
    )
    return LevelWindows(np.asarray(starts), v, f, ratio, channels, nperseg, dt)
