"""``road-env train-estimator`` (the deployable P2 estimator) and ``road-env evaluate`` (the P2 / P3 table)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from road_env.atomic import OutputBatch
from road_env.cli import Command, format_table, write_json_atomic
from road_env.cli_types import (
    check_distinct_outputs,
    csv_floats,
    csv_names,
    float_in,
    int_at_least,
    output_file,
    output_folder,
    pair_of_floats,
)
from road_env.parallel import add_arguments as add_parallel_arguments
from road_env.parallel import engine_from_args

_JSON = output_file((".json",))
_SPEED = float_in(0.0, 250.0, low_open=True, unit="km/h")


def _configure_train(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        metavar="PATH",
        required=True,
        type=output_file((".pt",)),
        help="model file to write (atomically), e.g. model.pt",
    )
    p.add_argument(
        "--sensors", type=csv_names, default=("heave_acc", "pitch_acc"), help="comma-separated channels"
    )
    p.add_argument(
        "--lag-s", type=float_in(0.0, 10.0, unit="s"), default=0.5, help="estimation lag [s] (default 0.5)"
    )
    p.add_argument(
        "--hours",
        type=float_in(0.0, 1000.0, low_open=True, unit="h"),
        default=1.0,
        help="hours of simulated driving (default 1)",
    )
    p.add_argument("--seed", type=int_at_least(0), default=0, help="training seed (train split streams)")
    p.add_argument(
        "--classes", type=csv_names, default=("A", "B", "C", "D", "E"), help="road classes drawn per record"
    )
    p.add_argument("--speeds", type=pair_of_floats, default=(30.0, 100.0), help="speed range low,high [km/h]")
    p.add_argument(
        "--noises",
        type=csv_floats,
        default=(0.0, 0.05),
        help="noise levels cycled per chunk (fraction of RMS)",
    )
    p.add_argument(
        "--window-s",
        type=float_in(0.0, 60.0, low_open=True, unit="s"),
        default=12.0,
        help="input history before the estimated sample [s]",
    )
    p.add_argument(
        "--block",
        type=int_at_least(1),
        default=5,
        help="taps older than 1 s + lag share a weight per BLOCK samples",
    )
    p.add_argument(
        "--speed-degree",
        type=int_at_least(0),
        default=0,
        help="speed schedule degree (>0 adds a speed input)",
    )
    p.add_argument(
        "--epochs", type=int_at_least(1), default=1, help="passes over the data (a linear LS fit needs 1)"
    )
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint OUT.ckpt")
    p.add_argument("--quick", action="store_true", help="6 minutes of driving (smoke test)")
    p.add_argument(
        "--json", metavar="PATH", type=_JSON, help="write training info and held-out scores as JSON"
    )
    p.add_argument(
        "--register",
        metavar="INDEX",
        type=_JSON,
        help="add/replace this model's entry (file, command, training time, held-out figures) in INDEX",
    )
    add_parallel_arguments(p)


def _run_train(args: argparse.Namespace) -> int:
    from estimators.training.wiener import TrainConfig, held_out_scores, train_estimator

    if args.epochs != 1:
        raise ValueError(
            f"--epochs={args.epochs}: the Wiener fit is exact least squares in one pass; only 1 is valid"
        )
    check_distinct_outputs({"--out": args.out, "--json": args.json, "--register": args.register})
    cfg = TrainConfig(
        sensors=tuple(args.sensors),
        lag_s=args.lag_s,
        hours=0.1 if args.quick else args.hours,
        seed=args.seed,
        road_classes=tuple(args.classes),
        speeds_kmh=tuple(args.speeds),
        noises=tuple(args.noises),
        window_s=args.window_s,
        block=args.block,
        speed_degree=args.speed_degree,
    )
    est, info = train_estimator(cfg, args.out, resume=args.resume, engine=engine_from_args(args))
    scores = held_out_scores(est, cfg)
    print(
        f"trained on {info['hours']:.2f} h ({info['n_records']} records) in {info['train_s']:.1f} s -> {args.out}"
    )
    print(
        "held-out (test split, 60 km/h, B+C, 5 % noise, causal 30 m band): "
        + ", ".join(f"{k} {v:.3f}" for k, v in scores.items())
    )
    if args.json:
        write_json_atomic(args.json, {"config": cfg.as_json(), "info": info, "held_out": scores})
    if args.register:
        _register(args, est, cfg, info, scores)
    return 0


def _register(args: argparse.Namespace, est, cfg, info: dict, scores: dict) -> None:
    import json
    import shlex
    import sys

    index = Path(args.register)
    data = json.loads(index.read_text()) if index.exists() else {"estimators": []}
    rel = Path(args.out).resolve().relative_to(index.parent.resolve()).as_posix()
    entry = {
        "file": rel,
        "sensors": list(est.sensors),
        "lag_s": cfg.lag_s,
        "command": "road-env " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        "train_s": round(info["train_s"], 2),
        "hours": info["hours"],
        "config": cfg.as_json(),
        "held_out": {
            "conditions": "test split, 60 km/h, classes B and C (4 records x 60 s each), 5 % noise, causal 30 m band",
            **scores,
        },
    }
    data["estimators"] = [e for e in data["estimators"] if e["file"] != rel] + [entry]
    data["estimators"].sort(key=lambda e: (len(e["sensors"]), e["sensors"], e["lag_s"]))
    write_json_atomic(index, data)


def _configure_evaluate(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="PATH", type=_JSON, help="write the rows as JSON")
    p.add_argument(
        "--out",
        metavar="DIR",
        type=output_folder,
        default="out/p2",
        help="folder for the figures (default: out/p2)",
    )
    p.add_argument("--quick", action="store_true", help="few conditions, short records (CI)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--seed", type=int_at_least(0), default=0, help="held-out seed")
    p.add_argument("--classes", type=csv_names, help="restrict to these road classes, e.g. B,C")
    p.add_argument("--speeds", type=csv_floats, help="restrict to these speeds [km/h], e.g. 60")
    p.add_argument("--noises", type=csv_floats, help="restrict to these noise levels, e.g. 0.05")
    add_parallel_arguments(p)


def _run_evaluate(args: argparse.Namespace) -> int:
    from estimators.evaluation.p2 import COLUMNS, evaluate

    t0 = time.perf_counter()
    rows = evaluate(
        quick=args.quick,
        seed=args.seed,
        progress=True,
        classes=args.classes,
        speeds=args.speeds,
        noises=args.noises,
        engine=engine_from_args(args),
    )
    print(
        "P2 (deployable, causal 30 m band: forward-only high-pass of estimate and reference) and P3 (offline, "
        "zero-phase band); held-out test seeds"
    )
    print(format_table(rows, COLUMNS))
    with OutputBatch() as batch:
        if not args.no_figures:
            from estimators.app.figures import evaluate_figures

            paths = evaluate_figures(rows, args.out, batch)
            print(f"{len(paths)} figures in {args.out}")
        if args.json:
            write_json_atomic(args.json, rows, batch)
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


COMMANDS = [
    Command(
        "train-estimator",
        "train the deployable (P2) road estimator on simulated driving (checkpoints, --resume)",
        _configure_train,
        _run_train,
    ),
    Command(
        "evaluate",
        "P2 (lags 0, wheelbase/speed, 0.5 s) and P3 scores of every estimator next to the bounds",
        _configure_evaluate,
        _run_evaluate,
    ),
]
