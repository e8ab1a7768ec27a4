"""``road-env evaluate-roughness``: is the roughness summary unbiased on held-out simulated logs?"""

from __future__ import annotations

import argparse

from road_env.cli import Command, write_json_atomic
from road_env.cli_types import (
    csv_names,
    float_in,
    int_at_least,
    output_file,
    param_type,
)

_JSON = output_file((".json",))
_SPEED = param_type("speed_kmh")


def _configure_roughness(p: argparse.ArgumentParser) -> None:
    from estimators.roughness.evaluate import CHANNELS, METHODS

    p.add_argument(
        "--n-per-class", type=int_at_least(3), default=40, help="held-out logs per class A-E (default 40)"
    )
    p.add_argument("--seed", type=int_at_least(0), default=2024, help="evaluation seed (default 2024)")
    p.add_argument(
        "--fit-seed", type=int_at_least(0), default=1, help="seed of the calibrated method's fit sims"
    )
    p.add_argument("--sensors", type=csv_names, default=CHANNELS, help="comma-separated channels")
    p.add_argument("--methods", type=csv_names, default=METHODS, help=f"some of {','.join(METHODS)}")
    p.add_argument(
        "--mismatch", type=float_in(0.5, 2.0), help="the true car's masses ×F and stiffnesses ÷F (e.g. 1.2)"
    )
    p.add_argument("--json", metavar="PATH", type=_JSON, help="write the rows as JSON")


def _run_roughness(args: argparse.Namespace) -> int:
    from estimators.evaluation.deployable import mismatched_vehicle
    from estimators.roughness.evaluate import METHODS, detail_lines, evaluate_roughness
    from estimators.roughness.evaluate import format_table as roughness_table

    bad = [m for m in args.methods if m not in METHODS]
    if bad:
        raise ValueError(f"--methods: unknown {bad}; choose from {list(METHODS)}")
    vehicle = None if args.mismatch is None else mismatched_vehicle(args.mismatch)
    res = evaluate_roughness(
        args.n_per_class,
        args.seed,
        args.fit_seed,
        tuple(args.sensors),
        methods=tuple(args.methods),
        vehicle=vehicle,
    )
    print(roughness_table(res))
    for line in detail_lines(res):
        print(line)
    if args.json:
        write_json_atomic(args.json, res)
    return 0


COMMANDS = [
    Command(
        "evaluate-roughness",
        "held-out check of the roughness summary (ISO class, Gd(n0), IRI) on simulated logs",
        _configure_roughness,
        _run_roughness,
    ),
]
