"""The ``road-env`` command line.

Core subcommands live here; the ``estimators`` and ``agents`` packages add theirs through the
``road_env.commands`` entry-point group (so ``road_env`` never imports them). Each subcommand is a
:class:`Command`. Errors in user input end the program with exit code 2 and a one-line reason.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import numbers
import os
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from road_env.atomic import OutputBatch, atomic_write
from road_env.cli_types import csv_names, int_at_least, output_file, param_type


@dataclass(frozen=True)
class Command:
    """One subcommand: ``configure`` adds its options to a parser, ``run`` does the work and returns an exit code."""

    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


def _strict(value: Any) -> Any:
    """NaN / ±inf → None (strict JSON has no such numbers), recursively through dicts, lists and tuples."""
    if isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral):
        f = float(value)  # also NumPy floating scalars
        return f if math.isfinite(f) else None
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    return value


def write_json_atomic(path: str | os.PathLike, data: Any, batch: OutputBatch | None = None) -> None:
    """Write ``data`` as strict JSON to ``path`` atomically (:mod:`road_env.atomic`; staged in ``batch`` if
    given): non-finite numbers become ``null``; the folder is created if needed."""

    def dump(fh: Any) -> None:
        json.dump(_strict(data), fh, indent=2, default=float, allow_nan=False)
        fh.write("\n")

    atomic_write(path, dump, text=True, batch=batch)


def format_table(rows: Iterable[dict[str, Any]], columns: list[str] | None = None) -> str:
    """Plain-text table of dict rows (floats to 4 significant digits)."""
    rows = list(rows)
    if not rows:
        return "(no rows)"
    columns = columns or list(rows[0])

    def cell(v: Any) -> str:
        if v is None:
            return ""
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    body = [[cell(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(b[i]) for b in body)) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True))
    sep = "  ".join("-" * w for w in widths)
    out = [line, sep] + ["  ".join(v.ljust(w) for v, w in zip(b, widths, strict=True)) for b in body]
    return "\n".join(out)


# ----------------------------------------------------------------------------------------------- simulate
def _configure_simulate(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", default="full", help="full | half | quarter (default: full)")
    p.add_argument(
        "--vehicle",
        choices=("linear", "nonlinear"),
        default="linear",
        help="the paper's linear car or the nonlinear one (measured dampers, stops, lift-off; default: linear)",
    )
    p.add_argument(
        "--road-profile", metavar="FILE", help="drive a measured distance/elevation profile instead"
    )
    p.add_argument("--road-class", default="B", help="ISO 8608 class A-H (default: B)")
    p.add_argument(
        "--speed-kmh",
        type=param_type("speed_kmh"),
        default=60.0,
        help="speed [km/h], 1-250 (default: 60)",
    )
    p.add_argument(
        "--duration-s",
        type=param_type("duration_s"),
        default=12.5,
        help="record length [s], up to 3600 (default: 12.5)",
    )
    p.add_argument(
        "--dt",
        type=param_type("dt"),
        default=0.01,
        help="sample interval [s], 0.0001-0.1 (default: 0.01)",
    )
    p.add_argument(
        "--channels",
        type=csv_names,
        default=None,
        help="comma-separated channels (default: heave_acc,pitch_acc)",
    )
    p.add_argument(
        "--sensor-noise",
        type=param_type("sensor_noise"),
        default=0.0,
        help="noise std / channel RMS (default: 0)",
    )
    p.add_argument(
        "--n-records", type=int_at_least(1), default=16, help="records simulated at once (default: 16)"
    )
    p.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (default: 0)")
    p.add_argument(
        "--json", metavar="PATH", type=output_file((".json",)), help="also write the summary as JSON"
    )


def _run_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from road_env.simulate import simulate

    channels = args.channels
    res = simulate(
        args.model,
        vehicle="nonlinear" if args.vehicle == "nonlinear" else None,
        road_profile=args.road_profile,
        road_class=args.road_class,
        speed_kmh=args.speed_kmh,
        duration_s=args.duration_s,
        dt=args.dt,
        channels=channels,
        sensor_noise=args.sensor_noise,
        n_records=args.n_records,
        seed=args.seed,
    )
    rows = [
        {
            "signal": name,
            "unit": _unit(name),
            "rms": float(np.sqrt(np.mean(res.channels[..., i] ** 2))),
            "peak": float(np.abs(res.channels[..., i]).max()),
        }
        for i, name in enumerate(res.channel_names)
    ] + [
        {
            "signal": f"road_{c or 'wheel'}",
            "unit": "m",
            "rms": float(res.road[..., j].std()),
            "peak": float(np.abs(res.road[..., j]).max()),
        }
        for j, c in enumerate(res.corner_names)
    ]
    road = (
        f"profile {args.road_profile} (class {res.road_class[0]})"
        if args.road_profile
        else f"class {args.road_class}"
    )
    print(
        f"{args.model} car ({args.vehicle}), {road}, {args.speed_kmh:g} km/h, {res.time.size} samples x "
        f"{args.n_records} records (dt {args.dt:g} s), sensor noise {args.sensor_noise:g}"
    )
    print(format_table(rows, ["signal", "unit", "rms", "peak"]))
    if res.events is not None:
        events = {name: int(counts.sum()) for name, counts in res.events.items()}
        print(
            "nonlinear events (samples, all corners and records): "
            + ", ".join(f"{k} {v}" for k, v in events.items())
        )
    if args.json:
        write_json_atomic(args.json, rows)
    return 0


def _unit(name: str) -> str:
    from road_env.vehicle import channel_unit

    return channel_unit(name)


# -------------------------------------------------------------------------------------------------- bench
def _benchmarks_dir() -> Path:
    d = Path(__file__).resolve().parents[1] / "benchmarks"
    if not d.is_dir():
        raise ValueError("benchmarks/ not found: `road-env bench` runs from a source checkout of road_env")
    return d


def _load_bench_module(name: str):
    path = _benchmarks_dir() / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"road_env_bench_{name}", path)
    if spec is None or spec.loader is None:
        raise ValueError(f"cannot load benchmark {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _configure_bench(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", metavar="PATH", type=output_file((".json",)), help="write the figures as JSON")
    p.add_argument("--quick", action="store_true", help="smaller sizes (seconds, noisier ratios)")


def _run_bench(args: argparse.Namespace) -> int:
    results: dict[str, Any] = {}
    for name in sorted(p.stem for p in _benchmarks_dir().glob("bench_*.py")):
        module = _load_bench_module(name)
        run = getattr(module, "run", None)
        if run is None:
            continue
        print(f"running {name} ...", file=sys.stderr)
        results.update(run(quick=args.quick))
    width = max(map(len, results), default=0)
    for key, value in results.items():
        print(
            f"{key.ljust(width)}  {value:.4g}" if isinstance(value, float) else f"{key.ljust(width)}  {value}"
        )
    if args.json:
        write_json_atomic(args.json, results)
    return 0


#: Environment variable that makes ``road-env`` re-raise an internal error with its traceback.
DEBUG_VARIABLE = "ROAD_ENV_DEBUG"

CORE_COMMANDS = (
    Command(
        "simulate",
        "simulate cars over ISO 8608 roads and print a signal summary",
        _configure_simulate,
        _run_simulate,
    ),
    Command(
        "bench", "run the peer benchmarks (ratios measured in one process)", _configure_bench, _run_bench
    ),
)


def _plugin_commands() -> list[Command]:
    found = []
    for ep in sorted(entry_points(group="road_env.commands"), key=lambda e: e.name):
        try:
            obj = ep.load()
        except ImportError as exc:  # an optional part (extra) not installed: say so, keep the other commands
            print(f"road-env: commands of {ep.value!r} unavailable: {exc}", file=sys.stderr)
            continue
        found.extend(obj if isinstance(obj, (list, tuple)) else [obj])
    return found


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump): ``road-env estimate: error: argument --seed: ...``."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="road-env",
        description="Cars over ISO 8608 roads: simulation, road-profile estimation and suspension agents.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)
    for cmd in (*CORE_COMMANDS, *_plugin_commands()):
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        cmd.configure(p)
        p.set_defaults(_run=cmd.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``road-env`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except (ValueError, OSError) as exc:  # bad input (InputTypeError included), unreadable files, full disk
        print(f"road-env {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"road-env {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a defect, not bad input: say so in one line (the traceback on request)
        if os.environ.get(DEBUG_VARIABLE):
            raise
        print(
            f"road-env {args.command}: internal error ({type(exc).__name__}: {_one_line(exc)}); this is a bug "
            f"in road-env, please report it with the command; {DEBUG_VARIABLE}=1 shows the traceback",
            file=sys.stderr,
        )
        return 1


def _one_line(exc: BaseException) -> str:
    """The exception's message on one line (OS errors as 'reason: file')."""
    if isinstance(exc, OSError) and exc.strerror and exc.filename:
        return f"{exc.strerror}: {exc.filename}"
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
