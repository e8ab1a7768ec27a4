"""``road-env estimate``: estimate the road profile from a measured sensor log (CSV).

::

    road-env estimate LOG.csv --out OUT.csv [--model PATH] [--speed-kmh V] [--plot PNG] [--json PATH]
                      [--band LO HI] [--no-unit-check]

The log is read and validated by :func:`estimators.logs.read_log` (rules and refusals there). The estimator is
``--model PATH`` (any saved estimator, loaded by :func:`estimators.io.load_estimator`) or, without it, the shipped
``estimators.default_estimator(sensors=...)`` for heave + pitch, or heave + roll + pitch when the log has a
``roll_acc`` column. Its ``sensors`` name the columns it needs and its ``dt`` the sample interval the log is
resampled to.

Output CSV columns: ``time`` [s], ``distance`` [m] travelled by the front axle since the first sample, and
``road_estimate`` [m], the front-left road at that time (``NaN`` where the estimator's delay taps and lag leave no
estimate). Printed (and written with ``--json``): the ISO 8608 class and Gd(n0) fitted (w = 2) to the estimate's
PSD, and the IRI of the estimate, both after a 5 s warm-up (the closed-loop estimate's start-up transient). The
default fit band is the temporal band 1–8 Hz mapped to space at the median speed (``n = f / v``), where body
accelerations carry the road best; ``--band`` overrides it in cycles/m.

An estimate is a least-squares one: its PSD is biased low by about R² (the squared correlation with the true road
in each band), so Gd(n0) tends to be underestimated — by ~0.6–0.7× for a linear ARX estimator on the paper's car —
and a road near the lower edge of its class can come out one class too smooth.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from road_env.atomic import atomic_write
from road_env.cli import Command, format_table, write_json_atomic

__all__ = ["COMMANDS", "estimate_log", "write_estimate_csv"]

WARMUP_S = 5.0
TEMPORAL_BAND_HZ = (1.0, 8.0)
DEFAULT_SENSOR_SETS = (("heave_acc", "roll_acc", "pitch_acc"), ("heave_acc", "pitch_acc"))


def _same_file(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _default_model(log: Path) -> Any:
    import estimators
    from estimators.logs import read_header

    names, _ = read_header(log)
    sensors = DEFAULT_SENSOR_SETS[0] if "roll_acc" in names else DEFAULT_SENSOR_SETS[1]
    factory = getattr(estimators, "default_estimator", None)
    if factory is None:
        raise ValueError(
            "this road_env ships no default estimator (estimators.default_estimator); pass --model PATH"
        )
    try:
        return factory(sensors=sensors)
    except (ValueError, FileNotFoundError) as exc:
        # Not shipped at the factory's default lag: take the longest shipped lag for these sensors, if any.
        entries_fn = getattr(estimators, "default_entries", None) or _deploy_entries()
        lags = sorted(
            float(e["lag_s"]) for e in (entries_fn() if entries_fn else []) if tuple(e["sensors"]) == sensors
        )
        if lags:
            return factory(sensors=sensors, lag_s=lags[-1])
        raise ValueError(f"default estimator unavailable: {exc}; pass --model PATH") from None


def _deploy_entries() -> Any:
    try:
        from estimators.deploy import default_entries
    except ImportError:
        return None
    return default_entries


def write_estimate_csv(path: str | os.PathLike[str], columns: dict[str, np.ndarray]) -> Path:
    """Write equal-length columns as CSV atomically (temporary file in the same folder, then ``os.replace``).

    NaN is written as ``NaN``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=np.float64) for n in names])

    def dump(fh: Any) -> None:
        fh.write(",".join(names) + "\n")
        for row in data:
            fh.write(",".join("NaN" if not math.isfinite(v) else f"{v:.10g}" for v in row) + "\n")

    atomic_write(path, dump, text=True)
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


def estimate_log(
    log: str | os.PathLike[str],
    estimator: Any,
    *,
    speed_kmh: float | None = None,
    band: tuple[float, float] | None = None,
    check_units: bool = True,
) -> dict[str, Any]:
    """Read ``log``, run ``estimator`` on it and characterise the estimate (what ``road-env estimate`` does).

    Returns a dict with ``time``, ``distance``, ``road_estimate`` (arrays on the model's time grid), ``dx``
    (spacing of the uniform-distance estimate used for the PSD [m]), ``profile`` (that estimate), ``summary``
    (JSON-ready scalars: class, Gd(n0), IRI, band, sizes) and ``notes`` (what was done to the log).
    """
    from estimators.logs import read_log
    from estimators.metrics import iri, iso_class_of_estimate
    from road_env.road import class_bounds

    log = Path(log)
    sensors = getattr(estimator, "sensors", None)
    if not sensors:
        raise ValueError(
            f"the model {type(estimator).__name__} has no sensor names, so the log's columns cannot be matched; "
            "refit it with sensors=(...)"
        )
    sensors = tuple(sensors)
    dt = getattr(estimator, "dt", None)
    time, cols, notes = read_log(log, sensors, ("speed",), dt=dt, check_units=check_units)
    if dt is None:
        dt = float(time[1] - time[0])
        notes.append(f"the model has no dt; using the log's interval {dt:g} s")
    n = len(time)
    if speed_kmh is not None:
        if not (math.isfinite(speed_kmh) and 0.0 < speed_kmh <= 250.0):
            raise ValueError(f"--speed-kmh must be in (0, 250] km/h, got {speed_kmh!r}")
        speed = np.full(n, speed_kmh / 3.6)
        if "speed" in cols and "speed" not in sensors:
            notes.append("--speed-kmh given: the log's speed column is not used for distance")
    elif "speed" in cols:
        speed = cols["speed"]
    else:
        raise ValueError(
            f"{log}: no speed — the log has no 'speed' column [m/s] and --speed-kmh was not given; distance "
            "along the road needs one of them"
        )
    u = np.column_stack([cols[s] for s in sensors])
    lag_steps = int(getattr(estimator, "lag_steps_", 0))
    try:
        est = np.asarray(estimator.predict(u), dtype=np.float64)
    except ValueError as exc:
        raise ValueError(f"{log}: {n} samples at dt {dt:g} s: {exc}") from None
    distance = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(time))])
    warm = math.ceil(WARMUP_S / dt - 1e-9)
    scored = est.copy()
    if np.isfinite(est).sum() - warm >= 512:
        scored[:warm] = np.nan
        notes.append(f"class and IRI exclude the first {WARMUP_S:g} s (the estimator's start-up transient)")
    else:
        notes.append(
            f"log too short for a {WARMUP_S:g} s warm-up: class and IRI include the start-up transient"
        )
    if np.isfinite(scored).sum() < 16:
        raise ValueError(
            f"{log}: only {int(np.isfinite(scored).sum())} samples carry an estimate; log a longer drive"
        )
    profile, dx = _uniform_in_distance(distance, scored)
    v_med = float(np.median(speed))
    if band is None:
        from road_env.road import DEFAULT_BAND

        lo = max(TEMPORAL_BAND_HZ[0] / v_med, DEFAULT_BAND[0])
        hi = min(TEMPORAL_BAND_HZ[1] / v_med, DEFAULT_BAND[1], 0.5 / dx)
        band = (lo, hi)
    band = (float(band[0]), float(band[1]))
    iso, gd = iso_class_of_estimate(profile, dx, band)
    road_iri = iri(profile, dx)
    lo_b, hi_b = class_bounds(iso)
    summary = {
        "log": str(log),
        "model": type(estimator).__name__,
        "sensors": list(sensors),
        "dt_s": dt,
        "lag_s": lag_steps * dt,
        "n_samples": n,
        "n_estimated": int(np.isfinite(est).sum()),
        "duration_s": float(time[-1] - time[0]),
        "distance_m": float(distance[-1]),
        "median_speed_kmh": v_med * 3.6,
        "iso_class": iso,
        "gd_n0_m3": gd,
        "class_bounds_m3": [lo_b, hi_b],
        "fit_band_cycles_per_m": list(band),
        "iri_m_per_km": road_iri,
        "warmup_s": WARMUP_S,
    }
    return {
        "time": time,
        "distance": distance,
        "road_estimate": est,
        "dx": dx,
        "profile": profile,
        "summary": summary,
        "notes": notes,
    }


# --------------------------------------------------------------------------------------------- the command
def _configure_estimate(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "log", metavar="LOG.csv", help="sensor log: time [s], heave_acc, pitch_acc[, roll_acc][, speed]"
    )
    p.add_argument("--out", metavar="OUT.csv", required=True, help="write time, distance, road_estimate here")
    p.add_argument("--model", metavar="PATH", help="saved estimator (default: the shipped default estimator)")
    p.add_argument("--speed-kmh", type=float, help="constant speed [km/h] (default: the log's speed column)")
    p.add_argument("--plot", metavar="PNG", help="draw the estimate over distance and its PSD vs ISO classes")
    p.add_argument("--json", metavar="PATH", help="also write the summary as JSON")
    p.add_argument(
        "--band",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        help="spatial band [cycles/m] of the Gd(n0) fit (default: 1-8 Hz at the median speed)",
    )
    p.add_argument("--no-unit-check", action="store_true", help="skip the unit-plausibility heuristics")


def _run_estimate(args: argparse.Namespace) -> int:
    log = Path(args.log)
    if not log.is_file():
        raise FileNotFoundError(f"log file {log} does not exist")
    for flag, value in (("--out", args.out), ("--plot", args.plot), ("--json", args.json)):
        if value and _same_file(Path(value), log):
            raise ValueError(f"{flag} {value} is the input log; refusing to overwrite it")
    outs = [v for v in (args.out, args.plot, args.json) if v]
    for i, a in enumerate(outs):
        for b in outs[i + 1 :]:
            if _same_file(Path(a), Path(b)):
                raise ValueError(f"two outputs name the same file {a}")
    if args.plot:
        import importlib.util

        if importlib.util.find_spec("matplotlib") is None:
            raise ValueError("--plot needs matplotlib: pip install 'road-env[plot]'")
    if args.model:
        from estimators.io import load_estimator

        estimator = load_estimator(args.model)
    else:
        estimator = _default_model(log)
    res = estimate_log(
        log, estimator, speed_kmh=args.speed_kmh, band=args.band, check_units=not args.no_unit_check
    )
    s = res["summary"]
    for note in res["notes"]:
        print(f"note: {note}")
    write_estimate_csv(
        args.out,
        {"time": res["time"], "distance": res["distance"], "road_estimate": res["road_estimate"]},
    )
    print(
        f"{log}: {s['n_samples']} samples over {s['duration_s']:.4g} s and {s['distance_m']:.4g} m "
        f"(median {s['median_speed_kmh']:.4g} km/h); model {s['model']} on {','.join(s['sensors'])}, "
        f"dt {s['dt_s']:g} s, lag {s['lag_s']:g} s"
    )
    lo, hi = s["class_bounds_m3"]
    rows = [
        {
            "quantity": "ISO 8608 class",
            "value": s["iso_class"],
            "unit": "",
            "note": f"Gd(n0) {lo * 1e6:g}–{hi * 1e6:g}e-6 m³",
        },
        {
            "quantity": "Gd(n0)",
            "value": s["gd_n0_m3"] * 1e6,
            "unit": "1e-6 m³",
            "note": "fit over {:.3g}–{:.3g} cycles/m, w = 2".format(*s["fit_band_cycles_per_m"]),
        },
        {"quantity": "IRI", "value": s["iri_m_per_km"], "unit": "m/km", "note": "of the estimate"},
    ]
    print(format_table(rows, ["quantity", "value", "unit", "note"]))
    print(f"estimate written to {args.out} ({s['n_estimated']} of {s['n_samples']} samples estimated)")
    if args.plot:
        from estimators.figures import estimate_figure

        estimate_figure(
            res["distance"],
            res["road_estimate"],
            res["profile"],
            res["dx"],
            args.plot,
            band=tuple(s["fit_band_cycles_per_m"]),
            title=f"Estimated front-left road from {log.name}",
        )
        print(f"figure written to {args.plot}")
    if args.json:
        write_json_atomic(args.json, {**s, "notes": res["notes"], "out": str(args.out)})
    return 0


COMMANDS = [
    Command(
        "estimate",
        "estimate the road profile, its ISO 8608 class and IRI from a sensor log (CSV)",
        _configure_estimate,
        _run_estimate,
    ),
]
