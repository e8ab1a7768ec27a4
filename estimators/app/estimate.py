"""Estimate the road from a logged drive, and summarise its roughness: what ``road-env estimate`` runs.

Two kinds of log:

* a **channel log** (CSV with ``time`` and the model's channels — ``heave_acc``, ``pitch_acc``, optionally
  ``roll_acc`` and ``speed``), read and validated by :func:`estimators.app.logs.read_log`: :func:`estimate_log`;
* a **raw phone / IMU log** (a phyphox export folder, or a CSV with ``acc_x … gyro_z``), converted to those
  channels by :mod:`estimators.app.phone` with braking and accelerating stretches masked
  (:mod:`estimators.app.manoeuvres`): :func:`estimate_phone_log`.

The estimator is a saved one (any kind, :func:`estimators.models.load_estimator`) or the shipped one
:func:`estimators.defaults.select_default` picks for the log's channels (the longest shipped lag, the most
accurate; no speed-scheduled model, as a logged speed comes from GPS).

Outputs: the road estimate over time and distance, and the **roughness summary** — Gd(n0) with its confidence
interval, the ISO 8608 class with the probability of each class, the IRI with its interval, and the same per
100 m segment (:func:`estimators.roughness.roughness_summary`). The summary is computed from the body
accelerations through the car's transfer function, not from the estimated profile: a least-squares estimate is
shrunk towards zero by about R² per band, so the class and IRI of the estimate itself read low (one class too
smooth on 30 % of simulated logs). That biased fit is still reported, as ``estimate_psd_fit``, for comparison.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from estimators.evaluation.metrics import iri, iso_class_of_estimate
from estimators.roughness import RoughnessResult, roughness_summary
from road_env.atomic import OutputBatch, atomic_write
from road_env.road import DEFAULT_BAND, class_bounds
from road_env.validation import check_param, kmh_to_m_s, m_s_to_kmh

from .logs import read_header, read_log

__all__ = [
    "BODY_CHANNELS",
    "default_model",
    "estimate_log",
    "estimate_phone_log",
    "is_phone_log",
    "write_estimate_csv",
]

WARMUP_S = 5.0
TEMPORAL_BAND_HZ = (1.0, 8.0)
#: Channels the roughness summary reads when the log has them.
BODY_CHANNELS = ("heave_acc", "roll_acc", "pitch_acc")


def is_phone_log(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a raw phone / IMU log (a folder, or a CSV with the IMU columns ``acc_x``…)."""
    path = Path(path)
    if path.is_dir():
        return True
    if not path.is_file():
        return False
    from .phone_io import CSV_COLUMNS

    names, _ = read_header(path)
    return set(CSV_COLUMNS["required"]) <= set(names)


def default_model(available: str | os.PathLike[str] | tuple[str, ...]) -> Any:
    """The shipped estimator for a log's columns (or the channel names given):
    :func:`estimators.defaults.select_default` at the longest lag, no speed-scheduled model."""
    from estimators.defaults import select_default

    names = tuple(available) if isinstance(available, tuple) else tuple(read_header(Path(available))[0])
    return select_default(names, lag="longest", speed_scheduled=False)


def write_estimate_csv(
    path: str | os.PathLike[str], columns: dict[str, np.ndarray], batch: OutputBatch | None = None
) -> Path:
    """Write equal-length columns as CSV atomically (staged in ``batch`` if given). NaN is written as ``NaN``.

    ``time`` is written losslessly (the shortest decimal that reads back to the same float: epoch timestamps
    of 1.7e9 s keep their milliseconds); the other columns with 10 significant digits.
    """
    path = Path(path)
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=np.float64) for n in names])
    exact = [n == "time" for n in names]

    def cell(v: float, lossless: bool) -> str:
        if not math.isfinite(v):
            return "NaN"
        return repr(float(v)) if lossless else f"{v:.10g}"

    def dump(fh: Any) -> None:
        fh.write(",".join(names) + "\n")
        for row in data:
            fh.write(",".join(cell(v, x) for v, x in zip(row, exact, strict=True)) + "\n")

    atomic_write(path, dump, text=True, batch=batch)
    return path


def _uniform_in_distance(distance: np.ndarray, estimate: np.ndarray) -> tuple[np.ndarray, float]:
    """The finite estimate on a uniform distance grid, and its spacing [m]."""
    ok = np.isfinite(estimate)
    d, e = distance[ok], estimate[ok]
    spacing = np.diff(d)
    if np.allclose(spacing, spacing[0], rtol=1e-6, atol=0.0):
        return e, float(spacing[0])
    dx = float((d[-1] - d[0]) / (len(d) - 1))
    grid = d[0] + dx * np.arange(len(d))
    return np.interp(grid, d, e), dx


def _check_band(band: Any, dx: float) -> tuple[float, float]:
    """The fit band [cycles/m]: ``0 < lo < hi <=`` the Nyquist frequency ``1 / (2 dx)`` of the profile."""
    lo, hi = float(band[0]), float(band[1])
    nyquist = 0.5 / dx
    if not (0.0 < lo < hi):
        raise ValueError(f"--band {lo:g} {hi:g}: need 0 < LO < HI [cycles/m]")
    if hi > nyquist * (1 + 1e-9):
        raise ValueError(
            f"--band {lo:g} {hi:g}: HI is above the profile's Nyquist frequency {nyquist:.4g} cycles/m "
            f"(samples every {dx:.4g} m); use HI <= {nyquist:.4g}"
        )
    return lo, hi


def _note_training_range(estimator: Any, speed: np.ndarray, notes: list[str]) -> None:
    """A note when the log's speeds leave the estimator's training range (its ``training_conditions_``)."""
    cond = getattr(estimator, "training_conditions_", None) or {}
    if "speeds_kmh" not in cond:
        return
    lo, hi = (float(v) for v in cond["speeds_kmh"])
    kmh = m_s_to_kmh(np.asarray(speed, float))
    outside = float(np.mean((kmh < lo) | (kmh > hi)))
    if outside > 0.0:
        notes.append(
            f"{outside:.0%} of the log is driven outside the model's training range {lo:g}–{hi:g} km/h "
            f"({kmh.min():.4g}–{kmh.max():.4g} km/h): the estimate there is extrapolated"
        )


def _sensors(estimator: Any) -> tuple[str, ...]:
    sensors = getattr(estimator, "sensors", None)
    if not sensors:
        raise ValueError(
            f"the model {type(estimator).__name__} has no sensor names, so the log's columns cannot be matched; "
            "refit it with sensors=(...)"
        )
    return tuple(sensors)


def _speed(log: Path, cols: dict, n: int, sensors: tuple, speed_kmh: float | None, notes: list) -> np.ndarray:
    if speed_kmh is not None:
        speed_kmh = check_param("speed_kmh", speed_kmh, "--speed-kmh")
        if "speed" in cols and "speed" not in sensors:
            notes.append("--speed-kmh given: the log's speed column is not used for distance")
        return np.full(n, kmh_to_m_s(speed_kmh))
    if "speed" in cols:
        return cols["speed"]
    raise ValueError(
        f"{log}: no speed — the log has no 'speed' column [m/s] and --speed-kmh was not given; distance "
        "along the road needs one of them"
    )


def _estimate_psd_fit(
    est: np.ndarray, distance: np.ndarray, speed: np.ndarray, dt: float, band: Any, notes: list
) -> tuple[dict[str, Any], np.ndarray, float]:
    """Class, Gd(n0) and IRI of the estimate itself (biased low; see the module docstring), after the
    warm-up; returns them, the uniform-distance profile and its spacing."""
    warm = math.ceil(WARMUP_S / dt - 1e-9)
    scored = est.copy()
    if np.isfinite(est).sum() - warm >= 512:
        scored[:warm] = np.nan
    else:
        notes.append(
            f"log too short for a {WARMUP_S:g} s warm-up: the profile fit includes the start-up transient"
        )
    if np.isfinite(scored).sum() < 16:
        raise ValueError(
            f"only {int(np.isfinite(scored).sum())} samples carry an estimate; log a longer drive"
        )
    profile, dx = _uniform_in_distance(distance, scored)
    if band is None:
        v_med = float(np.median(speed))
        band = (
            max(TEMPORAL_BAND_HZ[0] / v_med, DEFAULT_BAND[0]),
            min(TEMPORAL_BAND_HZ[1] / v_med, DEFAULT_BAND[1], 0.5 / dx),
        )
    band = _check_band(band, dx)
    iso, gd = iso_class_of_estimate(profile, dx, band)
    fit = {
        "iso_class": iso,
        "gd_n0_m3": gd,
        "iri_m_per_km": iri(profile, dx),
        "fit_band_cycles_per_m": list(band),
        "warmup_s": WARMUP_S,
        "note": "fit to the estimate's own PSD: biased low by about R² per band (a least-squares estimate)",
    }
    return fit, profile, dx


def _summary(rough: RoughnessResult, fit: dict[str, Any], base: dict[str, Any]) -> dict[str, Any]:
    lo_b, hi_b = class_bounds(rough.iso_class)
    return {
        **base,
        "iso_class": rough.iso_class,
        "class_probabilities": rough.class_probabilities,
        "gd_n0_m3": rough.gd_n0_m3,
        "gd_n0_interval_m3": list(rough.gd_n0_interval_m3),
        "class_bounds_m3": [lo_b, hi_b],
        "iri_m_per_km": rough.iri_m_per_km,
        "iri_interval_m_per_km": list(rough.iri_interval_m_per_km),
        "confidence": rough.diagnostics["jackknife"]["confidence"],
        "segments": rough.to_dict()["segments"],
        "roughness_method": rough.diagnostics["method"],
        "roughness_diagnostics": rough.diagnostics,
        "fit_band_cycles_per_m": fit["fit_band_cycles_per_m"],
        "estimate_psd_fit": fit,
    }


def estimate_log(
    log: str | os.PathLike[str],
    estimator: Any,
    *,
    speed_kmh: float | None = None,
    band: tuple[float, float] | None = None,
    check_units: bool = True,
    roughness_options: Any = None,
) -> dict[str, Any]:
    """Read a channel log, run ``estimator`` on it and summarise the road (module docstring).

    Returns a dict with ``time``, ``distance``, ``road_estimate`` (arrays on the model's time grid), ``dx``
    and ``profile`` (the estimate on a uniform distance grid), ``roughness``
    (:class:`~estimators.roughness.RoughnessResult`), ``summary`` (JSON-ready: class, its probabilities,
    Gd(n0) and IRI with intervals, segments, sizes) and ``notes`` (what was done to the log).
    """
    log = Path(log)
    sensors = _sensors(estimator)
    dt = getattr(estimator, "dt", None)
    optional = tuple(c for c in ("speed", *BODY_CHANNELS) if c not in sensors)
    time, cols, notes = read_log(log, sensors, optional, dt=dt, check_units=check_units)
    if dt is None:
        dt = float(time[1] - time[0])
        notes.append(f"the model has no dt; using the log's interval {dt:g} s")
    n = len(time)
    speed = _speed(log, cols, n, sensors, speed_kmh, notes)
    try:
        est = np.asarray(estimator.predict(np.column_stack([cols[s] for s in sensors])), dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{log}: {n} samples at dt {dt:g} s: {exc}") from None
    distance = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(time))])
    _note_training_range(estimator, speed, notes)
    fit, profile, dx = _estimate_psd_fit(est, distance, speed, dt, band, notes)
    body = tuple(c for c in BODY_CHANNELS if c in cols)
    rough = roughness_summary(
        np.column_stack([cols[c] for c in body]), speed, body, dt, options=roughness_options
    )
    base = {
        "log": str(log),
        "kind": "channel log",
        "model": type(estimator).__name__,
        "sensors": list(sensors),
        "dt_s": dt,
        "lag_s": int(getattr(estimator, "lag_steps_", 0)) * dt,
        "n_samples": n,
        "n_estimated": int(np.isfinite(est).sum()),
        "duration_s": float(time[-1] - time[0]),
        "distance_m": float(distance[-1]),
        "median_speed_kmh": m_s_to_kmh(float(np.median(speed))),
    }
    return {
        "time": time,
        "distance": distance,
        "road_estimate": est,
        "dx": dx,
        "profile": profile,
        "roughness": rough,
        "summary": _summary(rough, fit, base),
        "notes": notes,
    }


def estimate_phone_log(
    log: str | os.PathLike[str],
    estimator: Any = None,
    *,
    band: tuple[float, float] | None = None,
    phone_options: Any = None,
    roughness_options: Any = None,
    mask_manoeuvres: bool = True,
    accel_threshold_m_s2: float = 0.5,
    tilt_compensation: bool = False,
) -> dict[str, Any]:
    """Convert a raw phone / IMU log, estimate the road and summarise it (module docstring).

    Returns the dict of :func:`estimate_log` for the stretches joined end to end (``stretch`` numbers them;
    ``reported_profile`` is the estimate in its 30 m band, NaN where masked; ``manoeuvre`` marks braking and
    accelerating), and ``survey``, the :class:`~estimators.app.survey.PhoneSurvey` with every diagnostic.
    """
    from .survey import survey_phone_log

    if estimator is None:
        estimator = default_model(BODY_CHANNELS)
    sv = survey_phone_log(
        log,
        phone_options=phone_options,
        roughness_options=roughness_options,
        mask_manoeuvres=mask_manoeuvres,
        accel_threshold_m_s2=accel_threshold_m_s2,
        tilt_compensation=tilt_compensation,
        estimator=estimator,
    )
    offsets = np.cumsum([0.0] + [p["distance"][-1] for p in sv.profiles[:-1]])
    cat = {
        k: np.concatenate([p[k] for p in sv.profiles]) for k in ("time", "road_estimate", "reported_profile")
    }
    distance = np.concatenate([p["distance"] + o for p, o in zip(sv.profiles, offsets, strict=True)])
    manoeuvre = np.concatenate([p["manoeuvre"] for p in sv.profiles]).astype(float)
    stretch = np.concatenate([np.full(p["time"].size, i, float) for i, p in enumerate(sv.profiles)])
    dt = float(sv.conversion.diagnostics["options"]["dt"])
    speed = np.gradient(distance, dt)
    notes = [str(n) for n in sv.conversion.diagnostics.get("notes", [])]
    share = sv.diagnostics["manoeuvre_share_masked"]
    notes.append(f"{share:.1%} of the drive is braking or accelerating and is masked from the summary")
    fit, profile, dx = _estimate_psd_fit(cat["road_estimate"], distance, speed, dt, band, notes)
    base = {
        "log": str(log),
        "kind": "phone log",
        "model": type(estimator).__name__,
        "sensors": list(estimator.sensors),
        "dt_s": dt,
        "lag_s": int(getattr(estimator, "lag_steps_", 0)) * dt,
        "n_samples": int(cat["time"].size),
        "n_estimated": int(np.isfinite(cat["road_estimate"]).sum()),
        "n_stretches": len(sv.profiles),
        "duration_s": float(sum(p["time"][-1] - p["time"][0] for p in sv.profiles)),
        "distance_m": float(distance[-1]),
        "median_speed_kmh": m_s_to_kmh(float(np.median(speed))),
        "manoeuvre_share_masked": share,
        "survey": {k: v for k, v in sv.diagnostics.items() if k != "roughness"},
    }
    return {
        **cat,
        "distance": distance,
        "manoeuvre": manoeuvre,
        "stretch": stretch,
        "dx": dx,
        "profile": profile,
        "roughness": sv.roughness,
        "summary": _summary(sv.roughness, fit, base),
        "notes": notes,
        "survey": sv,
    }
