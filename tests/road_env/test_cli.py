"""The ``road-env`` command line: help, happy paths and bad-input exit codes, run in this process (``run_cli`` in
``tests/conftest.py``; the installed console script is smoke-tested in ``tests/test_cli_all.py``)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from road_env.validation import InputTypeError


def test_help_lists_every_subcommand(run_cli):
    out = run_cli("--help")
    assert out.returncode == 0
    for name in ("simulate", "bench", "reproduce", "bound"):
        assert name in out.stdout


def test_simulate_prints_summary_and_json(tmp_path, run_cli):
    path = tmp_path / "sim.json"
    out = run_cli("simulate", "--n-records", "2", "--duration-s", "2", "--json", str(path))
    assert out.returncode == 0, out.stderr
    assert "heave_acc" in out.stdout and "road_LF" in out.stdout
    rows = json.loads(path.read_text())
    assert {r["signal"] for r in rows} >= {"heave_acc", "pitch_acc", "road_RR"}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("simulate", "--road-class", "Z"), "unknown ISO 8608 road class 'Z'"),
        (("simulate", "--dt", "0"), "argument --dt: must be in [0.0001, 0.1] s, got '0'"),
        (("simulate", "--speed-kmh", "0.5"), "argument --speed-kmh: must be in [1, 250] km/h, got '0.5'"),
        (("simulate", "--model", "bus"), "unknown model 'bus'"),
        (("bound", "--sensors", "yaw_acc"), "unknown channel(s) ['yaw_acc']"),
        (("bound", "--speed-kmh", "-5"), "argument --speed-kmh: must be in [1, 250] km/h, got '-5'"),
    ],
)
def test_bad_input_exits_2_with_one_line_reason(args, message, run_cli):
    out = run_cli(*args)
    assert out.returncode == 2
    assert message in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_bound_prints_rmax(tmp_path, run_cli):
    path = tmp_path / "b.json"
    out = run_cli("bound", "--speed-kmh", "60", "--road-class", "B", "--noise", "0", "--json", str(path))
    assert out.returncode == 0, out.stderr
    (row,) = json.loads(path.read_text())
    assert 0.96 < row["R_max_full"] < 0.98


def test_json_is_strict(tmp_path):
    import json

    import numpy as np

    from road_env.cli import write_json_atomic

    path = tmp_path / "x.json"
    write_json_atomic(
        path, {"a": float("nan"), "b": [np.float32(1.5), np.float64("inf"), 3], "c": (True, "s")}
    )
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.5, None, 3], "c": [True, "s"]}


def test_simulate_the_nonlinear_car_and_a_measured_profile(run_cli):
    out = run_cli(
        "simulate", "--vehicle", "nonlinear", "--road-class", "E", "--speed-kmh", "100", "--duration-s", "3"
    )
    assert out.returncode == 0, out.stderr
    assert "nonlinear events" in out.stdout and "lift_off" in out.stdout
    profile = Path(__file__).resolve().parents[1] / "data" / "profiles" / "profile_1.txt"
    out = run_cli("simulate", "--road-profile", str(profile), "--duration-s", "3", "--n-records", "1")
    assert out.returncode == 0, out.stderr
    assert "profile" in out.stdout


@pytest.mark.parametrize(
    ("error", "code", "words"),
    [
        (ValueError("speed_kmh must be in [1, 250] km/h, got 0"), 2, "error: speed_kmh must be in"),
        (InputTypeError("model 'full' needs FullCarParams, got dict"), 2, "error: model 'full' needs"),
        (TypeError("unsupported operand type(s)"), 1, "internal error (TypeError: unsupported operand"),
        (KeyError("heave_acc"), 1, "internal error (KeyError: 'heave_acc')"),
    ],
)
def test_bad_input_and_defects_are_told_apart(monkeypatch, capsys, error, code, words):
    """Bad input (ValueError, InputTypeError) exits 2; any other exception is a defect: exit 1, one line that
    says so, and the traceback only with ROAD_ENV_DEBUG=1."""
    import road_env.cli as cli

    def run(args):
        raise error

    monkeypatch.delenv(cli.DEBUG_VARIABLE, raising=False)
    parser = cli.build_parser()
    args = parser.parse_args(["simulate"])
    monkeypatch.setattr(cli, "build_parser", lambda: _Fixed(parser, args, run))
    assert cli.main(["simulate"]) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "Traceback" not in err[0]
    if code == 1:
        monkeypatch.setenv(cli.DEBUG_VARIABLE, "1")
        with pytest.raises(type(error)):
            cli.main(["simulate"])


class _Fixed:
    """A parser whose parse_args returns ``args`` with ``_run`` replaced."""

    def __init__(self, parser, args, run):
        self.parser, self.args, self.run = parser, args, run

    def parse_args(self, argv):
        self.args._run = self.run
        return self.args
