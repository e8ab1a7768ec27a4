"""``road-env reproduce`` (the paper's P1 table and figures) and ``road-env bound`` (the physical limit)."""

from __future__ import annotations

import argparse
import time

from road_env.atomic import OutputBatch
from road_env.cli import Command, format_table, write_json_atomic
from road_env.cli_types import (
    csv_names,
    float_in,
    int_at_least,
    output_file,
    output_folder,
    param_type,
)

_JSON = output_file((".json",))
_SPEED = param_type("speed_kmh")


def _configure_reproduce(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="PATH", type=_JSON, help="write the rows as JSON")
    p.add_argument(
        "--out",
        metavar="DIR",
        type=output_folder,
        default="out/p1",
        help="folder for the figures (default: out/p1)",
    )
    p.add_argument(
        "--seeds", type=int_at_least(1), default=5, help="independent records per condition (default: 5)"
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")


def _run_reproduce(args: argparse.Namespace) -> int:
    from estimators.evaluation.paper_replication import run_p1

    t0 = time.perf_counter()
    rows, records, preds = run_p1(args.seeds, progress=True)
    cols = [
        "method",
        "inputs",
        "mode",
        "road_class",
        "noise",
        "R",
        "R_std",
        "rmse_m",
        "max_rel_err",
        "paper_R",
        "paper_rmse_m",
    ]
    short = [{**r, "inputs": "7 DOF acc" if r["inputs"].count(",") == 6 else r["inputs"]} for r in rows]
    print(
        f"P1 (paper protocol): 60 km/h, 1250 samples, train 850 / test 400 held-out; mean of {args.seeds} "
        "records; noise = std / channel RMS"
    )
    print(format_table(short, cols))
    print(
        "open_loop feeds the TRUE road back (paper); closed_loop feeds the network's own estimates (deployable)."
    )
    with OutputBatch() as batch:
        if not args.no_figures:
            from estimators.app.figures import p1_figures

            paths = p1_figures(records, preds, args.out, batch=batch)
            print(f"{len(paths)} figures in {args.out}")
        if args.json:
            write_json_atomic(args.json, rows, batch)
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def _configure_bound(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--sensors", type=csv_names, default=("heave_acc", "pitch_acc"), help="comma-separated channels"
    )
    p.add_argument("--model", default="full", help="full | half | quarter")
    p.add_argument("--speed-kmh", type=_SPEED, nargs="+", default=[30.0, 60.0, 100.0], help="speed(s) [km/h]")
    p.add_argument("--road-class", nargs="+", default=["B", "C"], help="ISO class(es)")
    p.add_argument(
        "--noise", type=float_in(0.0), nargs="+", default=[0.0, 0.05], help="noise level(s), fraction of RMS"
    )
    p.add_argument("--json", metavar="PATH", type=_JSON, help="write the rows as JSON")


def _run_bound(args: argparse.Namespace) -> int:
    from estimators.evaluation.bound import physical_limit

    sensors = tuple(args.sensors)
    rows = []
    for cls in args.road_class:
        for v in args.speed_kmh:
            for noise in args.noise:
                band = physical_limit(sensors, model=args.model, speed_kmh=v, road_class=cls, noise=noise)
                full = physical_limit(
                    sensors,
                    model=args.model,
                    speed_kmh=v,
                    road_class=cls,
                    noise=noise,
                    cutoff_wavelength_m=None,
                )
                rows.append(
                    {
                        "sensors": ",".join(sensors),
                        "road_class": cls,
                        "speed_kmh": v,
                        "noise": noise,
                        "R_max_band": band.R_max,
                        "R_max_full": full.R_max,
                    }
                )
    print(
        "Non-causal physical limit R_max (front-left road; band = 30 m high-pass reference, full = whole band)"
    )
    print(format_table(rows))
    if args.json:
        write_json_atomic(args.json, rows)
    return 0


COMMANDS = [
    Command(
        "reproduce",
        "reproduce the paper's P1 table and figures (open and closed loop)",
        _configure_reproduce,
        _run_reproduce,
    ),
    Command(
        "bound",
        "print the physical limit R_max of road estimation for chosen sensors",
        _configure_bound,
        _run_bound,
    ),
]
