"""The ``road-env`` command line: help, happy paths and bad-input exit codes, run in this process (``run_cli`` in
``tests/conftest.py``; the installed console script is smoke-tested in ``tests/test_cli_all.py``)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest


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
