"""Argument types and output checks shared by every ``road-env`` subcommand.

Each type is an ``argparse`` ``type=`` callable: a bad value ends the command before any work with one line
naming the flag (argparse adds ``argument --seed:``), the value and what is valid. Output paths are checked the
same way — not ``-``, not a folder, a writable folder (created if missing), a known file type — so a command never
computes for minutes and then fails to write; :func:`check_distinct_outputs` refuses two outputs naming the same
file or an output naming an input.

>>> import argparse
>>> p = argparse.ArgumentParser()
>>> _ = p.add_argument("--seed", type=int_at_least(0))
>>> p.parse_args(["--seed", "3"]).seed
3
>>> pair_of_floats("30,100")
(30.0, 100.0)
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from road_env.validation import PARAMETER_CONSTRAINTS

__all__ = [
    "check_distinct_outputs",
    "csv_floats",
    "csv_names",
    "float_in",
    "int_at_least",
    "output_file",
    "output_folder",
    "pair_of_floats",
    "param_type",
]


def _fail(message: str) -> None:
    raise argparse.ArgumentTypeError(message)


def int_at_least(minimum: int) -> Callable[[str], int]:
    """An integer >= ``minimum`` (``1e3`` and ``3.0`` are refused: give the integer)."""

    def parse(text: str) -> int:
        try:
            value = int(text.strip())
        except ValueError:
            _fail(f"must be an integer >= {minimum}, got {text!r}")
        if value < minimum:
            _fail(f"must be an integer >= {minimum}, got {text!r}")
        return value

    return parse


def _float(text: str) -> float:
    t = text.strip()
    if "_" in t:  # float() accepts 1_000; a log or a command line with it is a typo more often than not
        _fail(f"{text!r} is not a number (no underscores)")
    try:
        return float(t)
    except ValueError:
        _fail(f"{text!r} is not a number")
    raise AssertionError  # unreachable


def float_in(
    low: float | None = None, high: float | None = None, *, low_open: bool = False, unit: str = ""
) -> Callable[[str], float]:
    """A finite number in ``[low, high]`` (``(low, high]`` with ``low_open``); either bound may be None."""
    lo_sym = "(" if low_open else "["
    rng = f"{lo_sym}{'-inf' if low is None else f'{low:g}'}, {'inf' if high is None else f'{high:g}'}]"
    suffix = f" {unit}" if unit else ""

    def parse(text: str) -> float:
        v = _float(text)
        bad_low = low is not None and (v <= low if low_open else v < low)
        if not math.isfinite(v) or bad_low or (high is not None and v > high):
            _fail(f"must be a finite number in {rng}{suffix}, got {text!r}")
        return v

    return parse


def param_type(name: str) -> Callable[[str], float]:
    """The argument type of the library parameter ``name``: a number in its range of
    :data:`road_env.validation.PARAMETER_CONSTRAINTS` (the one the library checks), e.g.
    ``param_type("speed_kmh")`` accepts [1, 250] km/h."""
    interval = PARAMETER_CONSTRAINTS[name]

    def parse(text: str) -> float:
        try:
            v = _float(text)
        except argparse.ArgumentTypeError:
            _fail(f"{text!r} is not a number; must be in {interval}")
        if not interval.contains(v):
            _fail(f"must be in {interval}, got {text!r}")
        return v

    return parse


def csv_floats(text: str) -> tuple[float, ...]:
    """Comma-separated numbers, e.g. ``0,0.05``."""
    parts = [p for p in text.split(",") if p.strip()]
    if not parts:
        _fail(f"expected comma-separated numbers, got {text!r}")
    return tuple(_float(p) for p in parts)


def csv_names(text: str) -> tuple[str, ...]:
    """Comma-separated names without repeats, e.g. ``heave_acc,pitch_acc``."""
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if not names:
        _fail(f"expected comma-separated names, got {text!r}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        _fail(f"{text!r} repeats {dup}")
    return names


def pair_of_floats(text: str) -> tuple[float, float]:
    """``low,high`` with ``0 < low <= high``, e.g. a speed range ``30,100`` [km/h]."""
    values = csv_floats(text)
    if len(values) != 2:
        _fail(f"expected two numbers low,high (e.g. 30,100), got {text!r}")
    lo, hi = values
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        _fail(f"expected 0 < low <= high, got {text!r}")
    return lo, hi


def _writable_folder(path: Path) -> None:
    """The folder of ``path`` exists and is writable, or can be created inside a writable one."""
    parent = path.parent if str(path.parent) else Path(".")
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        _fail(f"{path}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        _fail(f"{path}: the folder {probe} is not writable")


def output_file(suffixes: Iterable[str] | None = None) -> Callable[[str], Path]:
    """A file to write: not ``-`` (standard output is not supported), not a folder, a writable folder, not a
    read-only file, and one of ``suffixes`` if given (e.g. ``(".png", ".pdf", ".svg")``)."""
    allowed = tuple(s.lower() for s in suffixes) if suffixes else None

    def parse(text: str) -> Path:
        if text.strip() in ("", "-"):
            _fail(f"{text!r}: writing to standard output is not supported; give a file name")
        path = Path(text).expanduser()
        if path.is_dir():
            _fail(f"{path} is a folder; give a file name inside it")
        if allowed is not None and path.suffix.lower() not in allowed:
            _fail(f"{path}: unknown file type {path.suffix or '(none)'!r}; use one of {list(allowed)}")
        if path.exists() and not os.access(path, os.W_OK):
            _fail(f"{path} exists and is read-only")
        _writable_folder(path)
        return path

    return parse


def output_folder(text: str) -> Path:
    """A folder to write files into (created if missing): not a file, inside a writable folder."""
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        _fail(f"{path} is a file, not a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            _fail(f"the folder {path} is not writable")
        return path
    _writable_folder(path / "x")
    return path


def _same(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_distinct_outputs(outputs: dict[str, Any], inputs: dict[str, Any] | None = None) -> None:
    """Refuse (``ValueError``) two outputs naming one file, or an output naming an input.

    ``outputs`` / ``inputs`` map a flag (``"--out"``) to its path (``None`` where not given)."""
    outs = [(flag, Path(v)) for flag, v in outputs.items() if v is not None]
    for flag, out in outs:
        for in_flag, inp in (inputs or {}).items():
            if inp is not None and _same(out, Path(inp)):
                raise ValueError(f"{flag} {out} is the input {in_flag}; refusing to overwrite it")
    for i, (fa, a) in enumerate(outs):
        for fb, b in outs[i + 1 :]:
            if _same(a, b):
                raise ValueError(f"{fa} and {fb} name the same file {a}")
