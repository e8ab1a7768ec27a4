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
    param_type,
)
from road_env.parallel import add_arguments as add_parallel_arguments
from road_env.parallel import engine_from_args

_JSON = output_file((".json",))
_SPEED = param_type("speed_kmh")


def _configure_train(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        metavar="PATH",
        required=True,
        type=output_file((".pt",)),
        help="model file to write (atomically), e.g. model.pt",
    )
    p.add_argument(
        "--kind",
        choices=("wiener", "bank", "neural"),
        default="wiener",
        help="wiener: linear filter (default); bank: RMS-scheduled linear filters; neural: linear + TCN residual",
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
        help="hours of simulated driving (default 1; neural/bank: of the linear car)",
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
        "--epochs",
        type=int_at_least(1),
        default=None,
        help="passes over the data (wiener: 1, a linear LS fit; neural: Adam epochs, default 12)",
    )
    p.add_argument(
        "--hours-nonlinear",
        type=float_in(0.0, 1000.0, unit="h"),
        default=1.0,
        help="neural/bank: hours of the nonlinear car (--hours is then the linear car's; default 1)",
    )
    p.add_argument(
        "--bank-out",
        metavar="PATH",
        type=output_file((".pt",)),
        help="--kind neural: also fit the RMS-scheduled bank on the same records and write it here",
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

    if args.kind != "wiener":
        return _run_train_learned(args)
    if args.epochs not in (None, 1):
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


def _run_train_learned(args: argparse.Namespace) -> int:
    """``--kind neural`` / ``--kind bank``: trained on both cars (:mod:`estimators.training.residual`)."""
    from estimators.training.residual import ResidualTrainConfig, train_bank, train_neural

    check_distinct_outputs(
        {"--out": args.out, "--json": args.json, "--register": args.register, "--bank-out": args.bank_out}
    )
    if args.bank_out is not None and args.kind != "neural":
        raise ValueError(f"--bank-out goes with --kind neural, not --kind {args.kind}")
    if args.kind == "bank" and args.resume:
        raise ValueError("--resume: the bank is one least-squares pass and has no checkpoint; drop --resume")
    cfg = ResidualTrainConfig(
        sensors=tuple(args.sensors),
        lag_s=args.lag_s,
        hours_linear=0.02 if args.quick else args.hours,
        hours_nonlinear=0.03 if args.quick else args.hours_nonlinear,
        seed=args.seed,
        road_classes=tuple(args.classes),
        speeds_kmh=tuple(args.speeds),
        noises=tuple(args.noises),
        **({"epochs": args.epochs} if args.epochs else {}),
        **({"record_s": 30.0, "chunk": 3} if args.quick else {}),
    )
    from estimators.training.residual import base_filter, training_data

    t0 = time.perf_counter()
    data = training_data(cfg, base_filter(cfg.sensors, cfg.lag_s, cfg.seed).sensors)
    t_sim = time.perf_counter() - t0  # the records are simulated once, shared by --bank-out
    if args.kind == "neural":
        est, info = train_neural(cfg, args.out, resume=args.resume, data=data)
    else:
        est, info = train_bank(cfg, args.out, data=data)
    outs = [(args.kind, est, info, args.out)]
    if args.bank_out is not None:
        bank, binfo = train_bank(cfg, args.bank_out, data=data)
        outs.append(("bank", bank, binfo, args.bank_out))
    for kind, model, minfo, path in outs:
        minfo["simulate_s"] = t_sim
        minfo["train_s"] = minfo["train_s"] + t_sim  # what one model costs, simulation included
        _report_learned(args, kind, model, cfg, minfo, path)
    return 0


def _report_learned(args: argparse.Namespace, kind: str, est, cfg, info: dict, path) -> None:
    from estimators.evaluation.selection import held_out_mix

    scores = held_out_mix(est, seed=args.seed)
    print(f"{kind}: trained on {info['hours']:.2f} h (both cars) in {info['train_s']:.1f} s -> {path}")
    print(
        "held-out mix (test split, classes A-E, 60/100 km/h, 5 % noise, causal 30 m band): "
        + ", ".join(f"{k} {v:.3f}" for k, v in scores.items())
    )
    if args.json and kind == args.kind:
        write_json_atomic(args.json, {"config": cfg.as_json(), "info": info, "held_out": scores})
    if args.register:
        _register(args, est, cfg, info, scores, kind=kind, conditions=HELD_OUT_MIX, out=path)


HELD_OUT_MIX = (
    "test split, linear and nonlinear car, classes A-E, 60 and 100 km/h, 5 % noise, causal 30 m band"
)


def _register(
    args: argparse.Namespace,
    est,
    cfg,
    info: dict,
    scores: dict,
    kind: str = "wiener",
    conditions: str | None = None,
    out: Path | None = None,
) -> None:
    import json
    import shlex
    import sys

    index = Path(args.register)
    data = json.loads(index.read_text()) if index.exists() else {"estimators": []}
    rel = Path(out or args.out).resolve().relative_to(index.parent.resolve()).as_posix()
    entry = {
        **({"kind": kind} if kind != "wiener" else {}),
        "file": rel,
        "sensors": list(est.sensors),
        "lag_s": cfg.lag_s,
        "command": "road-env " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        "train_s": round(info["train_s"], 2),
        "hours": info["hours"],
        "config": cfg.as_json(),
        "held_out": {
            "conditions": conditions
            or "test split, 60 km/h, classes B and C (4 records x 60 s each), 5 % noise, causal 30 m band",
            **scores,
        },
    }
    data["estimators"] = [e for e in data["estimators"] if e["file"] != rel] + [entry]
    data["estimators"].sort(
        key=lambda e: (e.get("kind", "wiener") != "wiener", len(e["sensors"]), e["sensors"], e["lag_s"])
    )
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
    p.add_argument("--cars", type=_cars, help="restrict to these cars: linear, nonlinear (default both)")
    p.add_argument(
        "--sensor-set",
        dest="sensor_sets",
        action="append",
        type=csv_names,
        help="restrict to this sensor set (repeatable), e.g. heave_acc,roll_acc,pitch_acc",
    )
    p.add_argument(
        "--baselines",
        type=_baselines,
        help="the trained baselines to run: narx,bp,arx (default: narx in --quick, all three else) or none",
    )
    add_parallel_arguments(p)


def _baselines(text: str) -> tuple[str, ...]:
    if text == "none":
        return ()
    names = csv_names(text)
    bad = [n for n in names if n not in ("narx", "bp", "arx")]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown baseline {bad[0]!r}; choose from narx, bp, arx or none")
    return names


def _cars(text: str) -> tuple[str, ...]:
    names = csv_names(text)
    bad = [n for n in names if n not in ("linear", "nonlinear")]
    if bad:
        raise argparse.ArgumentTypeError(f"unknown car {bad[0]!r}; choose from linear, nonlinear")
    return names


def _run_evaluate(args: argparse.Namespace) -> int:
    from estimators.evaluation.deployable import COLUMNS, evaluate

    t0 = time.perf_counter()
    rows = evaluate(
        quick=args.quick,
        seed=args.seed,
        progress=True,
        classes=args.classes,
        speeds=args.speeds,
        noises=args.noises,
        cars=args.cars,
        baselines=args.baselines,
        sensor_sets=args.sensor_sets,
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


def _configure_measure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int_at_least(0), default=0, help="held-out seed")
    p.add_argument(
        "--out",
        metavar="PATH",
        type=_JSON,
        default=None,
        help="where to write the measurement (default: estimators/shipped/selection.json)",
    )


def _run_measure(args: argparse.Namespace) -> int:
    from estimators.defaults import SELECTION
    from estimators.evaluation.selection import measure_kinds

    result = measure_kinds(seed=args.seed)
    print(format_table(result["rows"], ["kind", "sensors", "lag_s", "car", "R_band", "R_band_std"]))
    print(
        f"best on the mix: {result['best']} (mean R_band "
        + ", ".join(f"{k} {v:.4f}" for k, v in result["mean_R_band"].items())
        + ")"
    )
    write_json_atomic(args.out or SELECTION, result)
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
    Command(
        "measure-defaults",
        "score every shipped kind on a held-out mix of both cars and record the best (selection.json)",
        _configure_measure,
        _run_measure,
    ),
]
