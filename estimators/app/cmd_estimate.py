"""``road-env estimate``: the road profile, ISO 8608 class and IRI of a logged drive (channel CSV, phyphox, raw IMU)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from estimators.app.figures import FORMATS as FIGURE_FORMATS
from road_env.atomic import OutputBatch
from road_env.cli import Command, format_table, write_json_atomic
from road_env.cli_types import (
    check_distinct_outputs,
    csv_floats,
    float_in,
    output_file,
    pair_of_floats,
    param_type,
)

_JSON = output_file((".json",))
_SPEED = param_type("speed_kmh")


def _configure_estimate(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "log",
        metavar="LOG",
        help="a channel log (CSV: time [s], heave_acc, pitch_acc[, roll_acc][, speed]), a phyphox export folder, "
        "or a raw IMU CSV (time, acc_x..acc_z, gyro_x..gyro_z[, speed | lat, lon])",
    )
    p.add_argument(
        "--out",
        metavar="OUT.csv",
        required=True,
        type=output_file((".csv",)),
        help="write time, distance, road_estimate (and for phone logs reported_profile, manoeuvre, stretch)",
    )
    p.add_argument("--model", metavar="PATH", help="saved estimator (default: the shipped default estimator)")
    p.add_argument(
        "--speed-kmh", type=_SPEED, help="constant speed [km/h] (channel logs without a speed column)"
    )
    p.add_argument(
        "--plot",
        metavar="FIG",
        type=output_file(FIGURE_FORMATS),
        help="draw the estimate over distance and its PSD vs ISO classes (.png, .pdf or .svg)",
    )
    p.add_argument(
        "--json", metavar="PATH", type=_JSON, help="also write the summary and every diagnostic as JSON"
    )
    p.add_argument(
        "--segments",
        metavar="SEG.csv",
        type=output_file((".csv",)),
        help="write the segment table (start, end, Gd(n0), class, IRI with intervals) as CSV",
    )
    p.add_argument(
        "--band",
        type=float_in(0.0, low_open=True, unit="cycles/m"),
        nargs=2,
        metavar=("LO", "HI"),
        help="spatial band [cycles/m] of the estimate's own PSD fit (default: 1-8 Hz at the median speed)",
    )
    p.add_argument("--no-unit-check", action="store_true", help="skip the unit-plausibility heuristics")
    g = p.add_argument_group("roughness summary")
    g.add_argument(
        "--segment-length",
        type=float_in(1.0, 10000.0, unit="m"),
        default=100.0,
        help="segment length [m] (default 100)",
    )
    g.add_argument(
        "--confidence", type=float_in(0.5, 0.999), default=0.9, help="interval confidence (default 0.9)"
    )
    ph = p.add_argument_group("phone / IMU logs (docs/phone_logs.md)")
    ph.add_argument(
        "--sensor-position",
        type=csv_floats,
        metavar="X,Y,Z",
        help="phone position from the CG [m], x forward, y left, z up",
    )
    ph.add_argument(
        "--stretches",
        choices=("longest", "all"),
        default="longest",
        help="usable stretches to use (default longest)",
    )
    ph.add_argument(
        "--speed-source",
        choices=("auto", "doppler", "position"),
        default="auto",
        help="GPS speed (default auto)",
    )
    ph.add_argument("--no-gps-lag-correction", action="store_true", help="keep the GPS speed's own lag")
    ph.add_argument(
        "--forward-axis", type=csv_floats, metavar="X,Y,Z", help="known forward direction in phone axes"
    )
    ph.add_argument(
        "--time-window", type=pair_of_floats, metavar="T0,T1", help="only this part of the recording [s]"
    )
    ph.add_argument(
        "--differentiator",
        choices=("central", "stencil5"),
        default="central",
        help="gyro rate differentiator",
    )
    ph.add_argument(
        "--no-mask-manoeuvres", action="store_true", help="keep braking / accelerating in the summary"
    )
    ph.add_argument(
        "--manoeuvre-threshold",
        type=float_in(0.0, 10.0, low_open=True, unit="m/s²"),
        default=0.5,
        help="speed change that counts as a manoeuvre [m/s²] (default 0.5)",
    )
    ph.add_argument("--tilt-compensation", action="store_true", help="remove the body-tilt terms from heave")


def _phone_options(args: argparse.Namespace) -> dict:
    opts: dict = {
        "stretches": args.stretches,
        "speed_source": args.speed_source,
        "correct_gps_lag": not args.no_gps_lag_correction,
        "differentiator": args.differentiator,
    }
    for flag, key in (("sensor_position", "sensor_position_m"), ("forward_axis", "forward_phone_xyz")):
        value = getattr(args, flag)
        if value is not None:
            if len(value) != 3:
                raise ValueError(f"--{flag.replace('_', '-')} needs three numbers x,y,z, got {value}")
            opts[key] = value
    if args.time_window is not None:
        opts["time_window_s"] = args.time_window
    return opts


def _run_estimate(args: argparse.Namespace) -> int:
    from estimators.app.estimate import (
        default_model,
        estimate_log,
        estimate_phone_log,
        is_phone_log,
        write_estimate_csv,
    )

    log = Path(args.log)
    outputs = {"--out": args.out, "--plot": args.plot, "--json": args.json, "--segments": args.segments}
    check_distinct_outputs(outputs, {"LOG": log})
    if args.plot:
        import importlib.util

        if importlib.util.find_spec("matplotlib") is None:
            raise ValueError("--plot needs matplotlib: pip install 'road-env[plot]'")
    phone = is_phone_log(log)
    estimator = None
    if args.model:
        from estimators.models import load_estimator

        estimator = load_estimator(args.model)
    rough = {"segment_length_m": args.segment_length, "confidence": args.confidence}
    if phone:
        res = estimate_phone_log(
            log,
            estimator,
            band=args.band,
            phone_options=_phone_options(args),
            roughness_options=rough,
            mask_manoeuvres=not args.no_mask_manoeuvres,
            accel_threshold_m_s2=args.manoeuvre_threshold,
            tilt_compensation=args.tilt_compensation,
        )
        columns = ("time", "distance", "road_estimate", "reported_profile", "manoeuvre", "stretch")
    else:
        res = estimate_log(
            log,
            estimator or default_model(log),
            speed_kmh=args.speed_kmh,
            band=args.band,
            check_units=not args.no_unit_check,
            roughness_options=rough,
        )
        columns = ("time", "distance", "road_estimate")
    s = res["summary"]
    for note in res["notes"]:
        print(f"note: {note}")
    with OutputBatch() as batch:  # the CSVs, figure and JSON appear together or not at all
        write_estimate_csv(args.out, {c: res[c] for c in columns}, batch)
        if args.segments:
            write_estimate_csv(args.segments, _segment_columns(s["segments"]), batch)
        if args.plot:
            from estimators.app.figures import estimate_figure

            estimate_figure(
                res["distance"],
                res["road_estimate"],
                res["profile"],
                res["dx"],
                args.plot,
                band=tuple(s["fit_band_cycles_per_m"]),
                title=f"Estimated front-left road from {log.name}",
                batch=batch,
            )
        if args.json:
            write_json_atomic(args.json, {**s, "notes": res["notes"], "out": str(args.out)}, batch)
    _print_summary(log, s)
    print(f"estimate written to {args.out} ({s['n_estimated']} of {s['n_samples']} samples estimated)")
    for flag, path in (("segments", args.segments), ("figure", args.plot)):
        if path:
            print(f"{flag} written to {path}")
    return 0


def _segment_columns(seg: dict) -> dict:
    """The segment table as numeric CSV columns (the class as its index in A–H, NaN where not evaluated)."""
    from road_env.road import ISO_CLASSES

    cols = {
        k: np.asarray([np.nan if v is None else v for v in seg[k]], float) for k in seg if k != "iso_class"
    }
    cols["iso_class_index"] = np.asarray(
        [ISO_CLASSES.index(c) if c else np.nan for c in seg["iso_class"]], float
    )
    return cols


def _print_summary(log: Path, s: dict) -> None:
    print(
        f"{log}: {s['kind']}, {s['n_samples']} samples over {s['duration_s']:.4g} s and {s['distance_m']:.4g} m "
        f"(median {s['median_speed_kmh']:.4g} km/h); model {s['model']} on {','.join(s['sensors'])}, "
        f"dt {s['dt_s']:g} s, lag {s['lag_s']:g} s"
    )
    conf = f"{s['confidence']:.0%}"
    probs = ", ".join(f"{c} {p:.0%}" for c, p in s["class_probabilities"].items() if p >= 0.005)
    g_lo, g_hi = s["gd_n0_interval_m3"]
    i_lo, i_hi = s["iri_interval_m_per_km"]
    rows = [
        {"quantity": "ISO 8608 class", "value": s["iso_class"], "unit": "", "interval": "", "note": probs},
        {
            "quantity": "Gd(n0)",
            "value": s["gd_n0_m3"] * 1e6,
            "unit": "1e-6 m³",
            "interval": f"{g_lo * 1e6:.4g}–{g_hi * 1e6:.4g} ({conf})",
            "note": "w = 2, from the accelerations",
        },
        {
            "quantity": "IRI",
            "value": s["iri_m_per_km"],
            "unit": "m/km",
            "interval": f"{i_lo:.4g}–{i_hi:.4g} ({conf})",
            "note": "expected IRI of that road",
        },
    ]
    print(format_table(rows, ["quantity", "value", "unit", "interval", "note"]))
    seg = s["segments"]
    n = len(seg["start_m"])
    if n:
        table = [
            {
                "from_m": seg["start_m"][i],
                "to_m": seg["end_m"][i],
                "class": seg["iso_class"][i] or "-",
                "Gd_1e-6_m3": None if seg["gd_n0_m3"][i] is None else seg["gd_n0_m3"][i] * 1e6,
                "IRI_m_per_km": seg["iri_m_per_km"][i],
            }
            for i in range(min(n, 20))
        ]
        print(f"segments ({n}; the first {len(table)} below, all in --json / --segments):")
        print(format_table(table))


COMMANDS = [
    Command(
        "estimate",
        "estimate the road profile, its ISO 8608 class and IRI from a sensor log (CSV)",
        _configure_estimate,
        _run_estimate,
    ),
]
