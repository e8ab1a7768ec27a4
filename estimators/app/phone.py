"""Raw phone / IMU log → the model's channels (heave, pitch and roll acceleration at the CG, speed).

:func:`convert_phone_log` takes a phyphox export folder or a generic raw CSV (:mod:`estimators.app.phone_io`) and
returns a :class:`PhoneConversion`: one table of channels per usable stretch of the drive, on the model's time
grid, and a JSON-serialisable ``diagnostics`` dict recording every step. The steps, in order:

1. **Common grid.** Accelerometer and gyroscope are linearly interpolated onto ``t0 + k·dt`` (``t0`` the later of
   the two first samples; ``dt`` the model's, 0.01 s). A sensor faster than ``1.5/dt`` is first low-passed
   (zero-phase Butterworth, order 4, at 80 % of the grid's Nyquist frequency). A sensor interval longer than
   ``max_sensor_gap_s`` marks the grid samples inside it as a *gap*.
2. **Speed.** GPS Doppler speed per fix (or, with ``speed_source="position"``, the great-circle distance between
   consecutive fixes over their interval, dated at the interval's midpoint), linearly interpolated onto the grid
   after shifting the fixes back by the GPS lag measured in step 4 (``correct_gps_lag``). Samples further than
   ``max_gps_gap_s`` from a fix interval's ends, or slower than ``min_speed_m_s``, are unusable.
3. **Stretches.** Maximal runs of usable samples at least ``min_stretch_s`` long; ``stretches="longest"`` keeps
   the longest, ``"all"`` keeps every one.
4. **Axes** (:mod:`estimators.app.imu_align`): up from the mean specific force over the stretches, forward from
   the GPS speed changes (its correlation, gain, angle standard error and the GPS lag are reported; refused below
   ``min_forward_corr``), left = up × forward, checked against turning (refused when the lateral specific force
   does not follow ``v·ω_z``; the yaw offset the turns suggest is reported), mount drift (refused above
   ``max_mount_drift_deg``). Up is then refined once: the mean specific force is gravity *plus the car's mean
   acceleration* (mean ``dv/dt`` along forward, mean ``v·ω_z`` along left); subtracting the latter makes up
   independent of how many left or right turns the drive had (on the shared phone log the plain mean tilts up by
   0.4°, which leaks 0.7 % of the lateral acceleration into heave).
5. **Gravity.** The specific force is rotated into vehicle axes; heave is its up component minus its mean over
   the stretch (the mean is gravity, ``g·cos(tilt)``, not body motion; the model's heave is zero-mean).
6. **Angular acceleration.** The gyroscope rates in vehicle axes are low-passed (zero-phase Butterworth,
   ``rate_lowpass_order``, at ``rate_lowpass_hz``; no phase shift, gain 0.9993 at 8 Hz and 0.91 at 15 Hz for
   the defaults) and differentiated by central differences ``(x₁ − x₋₁)/(2·dt)`` (``differentiator="central"``, as the project's
   reference hand conversion), whose gain against an exact derivative is ``sin(ωdt)/(ωdt)``: 0.998 at 2 Hz,
   0.958 at 8 Hz, 0.86 at 15 Hz; ``"stencil5"`` uses ``(−x₂ + 8x₁ − 8x₋₁ + x₋₂)/(12·dt)`` instead (0.9975 at
   8 Hz, 0.976 at 15 Hz). Both are zero-phase.
7. **Lever arm.** With the sensor at ``r = sensor_position_m`` from the centre of gravity (vehicle axes, m), the
   acceleration there is ``a_cg + α×r + ω×(ω×r)``; the converter subtracts the last two terms, so heave is the
   CG's (pitch and roll are the same everywhere on a rigid body).

Output channels: ``heave_acc`` [m/s², up], ``pitch_acc`` [rad/s², positive nose down], ``roll_acc`` [rad/s²,
positive left side up], ``speed`` [m/s], plus ``forward_acc`` and ``lateral_acc`` [m/s², specific force along the
vehicle's forward and left axes: longitudinal / centripetal acceleration plus gravity through grade and
cross-slope] and ``pitch_rate``, ``roll_rate`` [rad/s, the low-passed rates of step 6], used by
:mod:`estimators.app.manoeuvres`.

Sign conventions are the project's (``road_env.vehicle.models.full_car``): body corners sit at
``z + (L/2)·φ − a·θ`` (front left), so θ > 0 lowers the front (nose down) and φ > 0 raises the left side. In
ISO 8855 axes (x forward, y left, z up) these are exactly the right-handed rotations about +y and +x, so
``pitch_acc = α_y`` and ``roll_acc = α_x``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal

from .imu_align import align_axes, lowpass
from .phone_io import RawImuLog, read_phone_log
from .phone_options import DIFFERENTIATORS, PhoneOptions

__all__ = ["CHANNELS", "PhoneConversion", "PhoneOptions", "PhoneStretch", "convert_phone_log"]

#: Output channels, in order.
CHANNELS = (
    "heave_acc",
    "pitch_acc",
    "roll_acc",
    "speed",
    "forward_acc",
    "lateral_acc",
    "pitch_rate",
    "roll_rate",
)
_EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True, eq=False)
class PhoneStretch:
    """One usable stretch: ``time`` (T,) [s, the log's clock] and ``channels`` (name → (T,) array, :data:`CHANNELS`)."""

    time: np.ndarray
    channels: dict[str, np.ndarray]

    @property
    def duration_s(self) -> float:
        return float(self.time[-1] - self.time[0])

    def table(self) -> dict[str, np.ndarray]:
        """``time`` and every channel, ready for a CSV writer (e.g. ``estimators.app.estimate.write_estimate_csv``)."""
        return {"time": self.time, **self.channels}


@dataclass(frozen=True, eq=False)
class PhoneConversion:
    """Result of :func:`convert_phone_log`.

    Attributes
    ----------
    stretches : tuple of PhoneStretch
        The longest usable stretch, or all of them in time order (``PhoneOptions.stretches``).
    diagnostics : dict
        JSON-serialisable record of every step: inputs, gaps, stretches, axes and their fit qualities, checks,
        filtering, lever arm, speed and its lag, channel RMS, notes.
    """

    stretches: tuple[PhoneStretch, ...]
    diagnostics: dict[str, Any] = field(default_factory=dict)

    @property
    def longest(self) -> PhoneStretch:
        return max(self.stretches, key=lambda s: s.time.size)

    @property
    def time(self) -> np.ndarray:
        """Time of the longest stretch [s]."""
        return self.longest.time

    @property
    def channels(self) -> dict[str, np.ndarray]:
        """Channels of the longest stretch."""
        return self.longest.channels


# ------------------------------------------------------------------------------------------------ steps
def _to_grid(t: np.ndarray, x: np.ndarray, grid: np.ndarray, dt: float, max_gap: float) -> tuple:
    """``x`` (N, 3) on ``grid``, and a mask of grid samples not inside a gap longer than ``max_gap``."""
    h = float(np.median(np.diff(t)))
    if h < dt / 1.5 and t.size > 30:
        x = scipy.signal.sosfiltfilt(
            scipy.signal.butter(4, 0.8 * 0.5 / dt, fs=1.0 / h, output="sos"), x, axis=0
        )
    out = np.column_stack([np.interp(grid, t, x[:, k]) for k in range(x.shape[1])])
    k = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
    ok = (t[k] - t[k - 1] <= max_gap) & (grid >= t[0]) & (grid <= t[-1])
    return out, ok, h


def _haversine(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    p1, p2 = np.radians(lat[:-1]), np.radians(lat[1:])
    dl = np.radians(lon[1:] - lon[:-1])
    a = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return 2.0 * _EARTH_RADIUS_M * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def _gps_speed(raw: RawImuLog, opts: PhoneOptions) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Fix times [s] and speeds [m/s] from the chosen source, and what was done."""
    if not raw.has_gps:
        raise ValueError(
            f"{raw.source}: no GPS fixes — the speed (and the forward axis) come from GPS; record the location "
            "sensor too (phyphox: Location.csv; CSV: a speed or lat/lon column)"
        )
    source = opts.speed_source
    if source == "auto":
        source = "doppler" if raw.gps_speed is not None else "position"
    if source == "doppler":
        if raw.gps_speed is None:
            raise ValueError(
                f"{raw.source}: the GPS has no speed (velocity) column; use speed_source='position'"
            )
        known = np.isfinite(raw.gps_speed)
        if known.mean() < 0.5:
            raise ValueError(
                f"{raw.source}: the GPS fixes carry no velocity ({int(known.sum())} of {known.size} known) — the "
                "receiver gave no Doppler speed; pass speed_source='position' to derive it from the fixes"
            )
        return raw.gps_time, raw.gps_speed, {"source": "GPS Doppler velocity", "fixes": int(known.sum())}
    if raw.gps_lat is None or raw.gps_lon is None:
        raise ValueError(f"{raw.source}: speed_source='position' needs GPS latitude and longitude columns")
    ok = np.isfinite(raw.gps_lat) & np.isfinite(raw.gps_lon)
    t, lat, lon = raw.gps_time[ok], raw.gps_lat[ok], raw.gps_lon[ok]
    if t.size < 3:
        raise ValueError(f"{raw.source}: only {t.size} GPS positions; cannot derive a speed")
    v = _haversine(lat, lon) / np.diff(t)
    return (
        0.5 * (t[1:] + t[:-1]),
        v,
        {"source": "GPS positions (great-circle distance / interval)", "fixes": int(t.size)},
    )


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of each run of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _angular_acc(rate: np.ndarray, opts: PhoneOptions) -> tuple[np.ndarray, np.ndarray]:
    """Low-passed rates and their derivative along axis 0 (``opts.differentiator``)."""
    smooth = lowpass(rate, opts.rate_lowpass_hz, opts.dt, opts.rate_lowpass_order)
    if opts.differentiator == "central":
        return smooth, np.gradient(smooth, opts.dt, axis=0)
    return smooth, scipy.signal.savgol_filter(smooth, 5, 4, deriv=1, delta=opts.dt, axis=0)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean((x - x.mean()) ** 2)))


def _filter_gains(opts: PhoneOptions) -> dict[str, float]:
    """Gain of low-pass × stencil against an exact derivative at a few frequencies (for the diagnostics)."""
    out = {}
    for f in (1.0, 8.0, 15.0):
        wdt = 2 * np.pi * f * opts.dt
        if opts.differentiator == "central":
            stencil = np.sin(wdt) / wdt
        else:
            stencil = (8 * np.sin(wdt) - np.sin(2 * wdt)) / (6 * wdt)
        lp = 1.0 / (1.0 + (f / opts.rate_lowpass_hz) ** (2 * opts.rate_lowpass_order))
        out[f"{f:g}_hz"] = float(stencil * lp)
    return out


def convert_phone_log(
    log: str | os.PathLike[str] | RawImuLog, options: PhoneOptions | Mapping[str, Any] | None = None
) -> PhoneConversion:
    """Convert a raw phone / IMU log to the model's channels (steps in the module docstring).

    Parameters
    ----------
    log
        A phyphox export folder, a generic raw CSV, or an already read :class:`RawImuLog`.
    options
        :class:`PhoneOptions` or a mapping of its fields (unknown keys raise).

    Returns
    -------
    PhoneConversion
        The stretches (channels on the model's grid) and the diagnostics.

    Raises
    ------
    ValueError
        One line naming the problem: missing sensor files, no GPS or no GPS speed, no usable stretch, a poor
        forward fit, a failed turning check, a phone that moved in its holder, bad options.
    """
    opts = options if isinstance(options, PhoneOptions) else PhoneOptions.from_dict(dict(options or {}))
    raw = log if isinstance(log, RawImuLog) else read_phone_log(log)
    dt = opts.dt
    diag: dict[str, Any] = {
        "source": raw.source,
        "kind": raw.kind,
        "options": opts.to_dict(),
        "notes": list(raw.notes),
    }
    t0 = max(raw.acc_time[0], raw.gyro_time[0])
    t1 = min(raw.acc_time[-1], raw.gyro_time[-1])
    if opts.time_window_s is not None:
        t0, t1 = max(t0, opts.time_window_s[0]), min(t1, opts.time_window_s[1])
    if t1 - t0 < opts.min_stretch_s:
        raise ValueError(
            f"{raw.source}: only {max(t1 - t0, 0):.3g} s of IMU data (need {opts.min_stretch_s:g} s)"
        )
    grid = t0 + dt * np.arange(math.floor((t1 - t0) / dt + 1e-9) + 1)
    acc, ok_a, h_a = _to_grid(raw.acc_time, raw.acc, grid, dt, opts.max_sensor_gap_s)
    gyro, ok_g, h_g = _to_grid(raw.gyro_time, raw.gyro, grid, dt, opts.max_sensor_gap_s)
    fix_t, fix_v, speed_diag = _gps_speed(raw, opts)
    known = np.isfinite(fix_v)
    ft, fv = fix_t[known], fix_v[known]
    diag["input"] = {
        "accelerometer_interval_s": h_a,
        "gyroscope_interval_s": h_g,
        "grid_start_s": float(grid[0]),
        "grid_samples": int(grid.size),
        "accelerometer_gap_samples": int((~ok_a).sum()),
        "gyroscope_gap_samples": int((~ok_g).sum()),
    }
    usable, gps_ok, speed = _usable(grid, ok_a & ok_g, ft, fv, 0.0, opts)
    runs = [r for r in _runs(usable) if (r[1] - r[0]) * dt >= opts.min_stretch_s]
    if not runs:
        raise ValueError(
            f"{raw.source}: no stretch of {opts.min_stretch_s:g} s without sensor gaps (> {opts.max_sensor_gap_s:g} "
            f"s), GPS gaps (> {opts.max_gps_gap_s:g} s) or standstill (< {opts.min_speed_m_s:g} m/s)"
        )
    in_runs = np.zeros_like(usable)
    for a, b in runs:
        in_runs[a:b] = True
    R, lag, g = align_axes(grid, acc, gyro, in_runs, runs, ft, fv, opts, diag)
    if lag:
        usable, gps_ok, speed = _usable(grid, ok_a & ok_g, ft, fv, lag, opts)
        runs = [r for r in _runs(usable) if (r[1] - r[0]) * dt >= opts.min_stretch_s]
    speed_diag.update(
        {
            "lag_s": lag,
            "lag_note": (
                "GPS speed lags the car by the lag of the forward fit; fixes shifted back by it"
                if opts.correct_gps_lag
                else "not corrected: the speed lags the car by the forward fit's lag"
            ),
            "interpolation": "linear between fixes",
        }
    )
    diag["speed"] = speed_diag
    stretches = _channels(grid, acc @ R.T, gyro @ R.T, speed, g, runs, opts, diag)
    diag["stretches"] = _stretch_table(grid, speed, runs, ok_a & ok_g, gps_ok, opts, stretches)
    return PhoneConversion(stretches, diag)


def _usable(
    grid: np.ndarray, imu_ok: np.ndarray, ft: np.ndarray, fv: np.ndarray, lag: float, opts: PhoneOptions
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Usable mask, GPS-coverage mask and the speed on the grid for GPS lag ``lag`` [s]."""
    t = ft - lag
    speed = np.interp(grid, t, fv)
    k = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
    gps_ok = (t[k] - t[k - 1] <= opts.max_gps_gap_s) & (grid >= t[0]) & (grid <= t[-1])
    return imu_ok & gps_ok & (speed >= opts.min_speed_m_s), gps_ok, speed


def _channels(
    grid: np.ndarray,
    f_v: np.ndarray,
    w_v: np.ndarray,
    speed: np.ndarray,
    g: float,
    runs: list[tuple[int, int]],
    opts: PhoneOptions,
    diag: dict[str, Any],
) -> tuple[PhoneStretch, ...]:
    """Steps 5–7 per stretch."""
    r = np.asarray(opts.sensor_position_m)
    if opts.stretches == "longest":
        runs = [max(runs, key=lambda ab: ab[1] - ab[0])]
    out, lever_rms = [], []
    for a, b in runs:
        w, alpha = _angular_acc(w_v[a:b], opts)
        lever = np.cross(alpha, r) + np.cross(w, np.cross(w, r))
        a_cg = f_v[a:b] - lever
        lever_rms.append(_rms(lever[:, 2]))
        ch = {
            "heave_acc": a_cg[:, 2] - a_cg[:, 2].mean(),
            "pitch_acc": alpha[:, 1],
            "roll_acc": alpha[:, 0],
            "speed": speed[a:b].copy(),
            "forward_acc": a_cg[:, 0],
            "pitch_rate": w[:, 1],
            "roll_rate": w[:, 0],
            "lateral_acc": a_cg[:, 1],
        }
        out.append(PhoneStretch(grid[a:b].copy(), ch))
    diag["filtering"] = {
        "rates_lowpass": f"zero-phase Butterworth order {opts.rate_lowpass_order} at {opts.rate_lowpass_hz:g} Hz",
        "differentiator": DIFFERENTIATORS[opts.differentiator],
        "gain_vs_exact_derivative": _filter_gains(opts),
        "resampling": "linear interpolation onto the grid (anti-alias low-pass first if faster than 1.5/dt)",
    }
    diag["lever_arm"] = {
        "sensor_position_m": list(r),
        "frame": "vehicle axes from the CG: x forward, y left, z up",
        "heave_correction_rms_m_s2": lever_rms,
    }
    diag["conventions"] = {
        "heave_acc": "m/s², up, at the CG (sensor_position corrects the lever arm)",
        "pitch_acc": "rad/s², positive nose down (front corners at z - a·θ)",
        "roll_acc": "rad/s², positive left side up (left corners at z + (L/2)·φ)",
        "speed": "m/s, from GPS",
    }
    return tuple(out)


def _stretch_table(
    grid: np.ndarray,
    speed: np.ndarray,
    runs: list[tuple[int, int]],
    imu_ok: np.ndarray,
    gps_ok: np.ndarray,
    opts: PhoneOptions,
    stretches: tuple[PhoneStretch, ...],
) -> dict[str, Any]:
    dt = opts.dt
    rows = [
        {
            "start_s": float(grid[a]),
            "end_s": float(grid[b - 1]),
            "duration_s": (b - a) * dt,
            "distance_m": float(np.sum(speed[a:b]) * dt),
        }
        for a, b in runs
    ]
    return {
        "usable": rows,
        "returned": opts.stretches,
        "n_returned": len(stretches),
        "share_of_recording_usable": float(sum(b - a for a, b in runs) / grid.size),
        "cut_samples": {
            "sensor_gap": int((~imu_ok).sum()),
            "gps_gap": int((~gps_ok).sum()),
            "standstill": int((gps_ok & (speed < opts.min_speed_m_s)).sum()),
        },
        "channel_rms": [{k: _rms(v) for k, v in s.channels.items()} for s in stretches],
    }
