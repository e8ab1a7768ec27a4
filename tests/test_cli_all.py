"""Every ``road-env`` subcommand as a user runs it: happy paths and bad input (exit 2 and a one-line reason on
stderr), including ``estimate`` on simulated logs written as CSV.

The commands run in this process (``run_cli``: ``road_env.cli.main``, the console script's code path); the
installed console script itself is exercised once per command in a subprocess (``road_env_script``), the
``--help`` listing in the default tier and the rest in the slow tier.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from road_env.simulate import simulate

SENSORS = ("heave_acc", "pitch_acc")


def assert_refused(out, message: str) -> str:
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "Traceback" not in out.stderr, out.stderr
    assert message in lines[0], lines[0]
    return lines[0]


# -------------------------------------------------------------------------------------- core and plug-ins
def test_help_lists_every_subcommand(run_cli):
    out = run_cli("--help")
    assert out.returncode == 0
    for name in ("simulate", "bench", "reproduce", "bound", "estimate"):
        assert name in out.stdout


def test_simulate_happy_path(tmp_path, run_cli):
    path = tmp_path / "s.json"
    out = run_cli(
        "simulate", "--n-records", "2", "--duration-s", "2", "--road-class", "C", "--json", str(path)
    )
    assert out.returncode == 0, out.stderr
    assert "class C" in out.stdout
    assert {r["signal"] for r in json.loads(path.read_text())} >= {"heave_acc", "pitch_acc"}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("simulate", "--road-class", "Z"), "unknown ISO 8608 road class 'Z'"),
        (("simulate", "--n-records", "0"), "argument --n-records: must be an integer >= 1, got '0'"),
        (("simulate", "--duration-s", "-1"), "argument --duration-s: must be in (0, 3600] s, got '-1'"),
        (("bound", "--sensors", "yaw_acc"), "unknown channel(s) ['yaw_acc']"),
        (("bound", "--road-class", "Q"), "unknown ISO 8608 road class 'Q'"),
        (("reproduce", "--seeds", "0", "--no-figures"), "argument --seeds: must be an integer >= 1, got '0'"),
    ],
    ids=["sim-class", "sim-records", "sim-duration", "bound-sensor", "bound-class", "reproduce-seeds"],
)
def test_core_bad_input(args, message, run_cli):
    assert_refused(run_cli(*args), message)


def test_argparse_errors_exit_2_on_one_line(run_cli):
    assert_refused(run_cli("simulate", "--speed-kmh", "fast"), "argument --speed-kmh: 'fast' is not a number")


def test_bound_happy_path(tmp_path, run_cli):
    path = tmp_path / "b.json"
    out = run_cli("bound", "--speed-kmh", "60", "--road-class", "C", "--noise", "0", "--json", str(path))
    assert out.returncode == 0, out.stderr
    (row,) = json.loads(path.read_text())
    assert 0.0 < row["R_max_band"] <= 1.0


def test_reproduce_one_seed_without_figures(tmp_path, run_cli, monkeypatch):
    monkeypatch.chdir(tmp_path)  # so that a default output folder would show up in tmp_path
    path = tmp_path / "p1.json"
    out = run_cli("reproduce", "--seeds", "1", "--no-figures", "--json", str(path))
    assert out.returncode == 0, out.stderr
    assert "P1 (paper protocol)" in out.stdout
    rows = json.loads(path.read_text())
    assert {r["road_class"] for r in rows} == {"B", "C"}
    assert not (tmp_path / "out").exists()


def test_bench_loads_every_benchmark():
    """What ``bench`` runs, loaded but not run (its quick run is a slow-tier smoke test): every
    ``benchmarks/bench_*.py`` imports and has the ``run(quick)`` the command calls."""
    import inspect

    from road_env import cli

    names = sorted(p.stem for p in cli._benchmarks_dir().glob("bench_*.py"))
    assert {"bench_env", "bench_sim", "bench_estimators"} <= set(names)
    for name in names:
        run = getattr(cli._load_bench_module(name), "run", None)
        assert callable(run) and "quick" in inspect.signature(run).parameters, name


def test_plugin_commands_refuse_bad_input_in_process(run_cli):
    """The estimators' commands without a cheap happy path here (their runs are tested in tests/estimators)."""
    assert_refused(
        run_cli("measure-defaults", "--seed", "x"), "argument --seed: must be an integer >= 0, got 'x'"
    )
    assert_refused(run_cli("train-estimator", "--kind", "lstm", "--out", "m.pt"), "invalid choice: 'lstm'")


# ------------------------------------------------------------------------------------------------ estimate
@pytest.fixture
def model_path(arx_model_path) -> Path:
    """The session's ARX model file (``tests/conftest.py``)."""
    return arx_model_path


def write_sim_log(path: Path, road_class: str = "C", *, seed: int = 1, duration_s: float = 60.0, speed=True):
    """Simulate a record and write it as a CSV log; returns the simulation."""
    channels = (*SENSORS, "speed") if speed else SENSORS
    sim = simulate(
        "full", road_class=road_class, speed_kmh=60.0, duration_s=duration_s, channels=channels, seed=seed
    )
    data = np.column_stack([sim.time, sim.channels[0]])
    np.savetxt(path, data, delimiter=",", header=",".join(("time", *channels)), comments="", fmt="%.8g")
    return sim


@pytest.fixture(scope="module")
def log_c(tmp_path_factory) -> tuple[Path, object]:
    path = tmp_path_factory.mktemp("logs") / "class_c.csv"
    return path, write_sim_log(path, "C", seed=1)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_estimate_recovers_class_c(tmp_path, model_path, log_c, run_cli):
    log, sim = log_c
    before = digest(log)
    out_csv, js, png = tmp_path / "est.csv", tmp_path / "est.json", tmp_path / "est.png"
    out = run_cli(
        "estimate",
        str(log),
        "--out",
        str(out_csv),
        "--model",
        str(model_path),
        "--json",
        str(js),
        "--plot",
        str(png),
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads(js.read_text())
    assert summary["iso_class"] == "C", summary
    assert 128e-6 <= summary["gd_n0_m3"] < 512e-6
    assert "ISO 8608 class  C" in out.stdout
    assert png.stat().st_size > 10_000
    assert digest(log) == before  # the input is never touched
    # the CSV: time, distance, road_estimate; NaN over the lag (50 samples) at the end and, at the start,
    # where the 60 input taps do not exist yet (59 samples, 50 of them shifted out by the lag alignment)
    header = out_csv.read_text().splitlines()[0]
    assert header == "time,distance,road_estimate"
    table = np.genfromtxt(out_csv, delimiter=",", skip_header=1)
    np.testing.assert_allclose(table[:, 0], sim.time, atol=1e-9)
    np.testing.assert_allclose(table[:, 1], sim.time * 60.0 / 3.6, rtol=1e-6, atol=1e-6)
    est = table[:, 2]
    assert np.isnan(est[-50:]).all() and np.isnan(est[:9]).all()
    ok = np.isfinite(est)
    assert ok.sum() == len(est) - 50 - 9
    # and it is an estimate of the road (closed loop, full band)
    r = np.corrcoef(est[ok][500:], sim.road[0, ok, 0][500:])[0, 1]
    assert r > 0.6, r
    assert summary["iri_m_per_km"] > 0.0
    assert not list(tmp_path.glob(".*.tmp"))  # atomic writes leave no temporary files


def test_estimate_with_speed_option_and_semicolons(tmp_path, model_path, log_c, run_cli):
    log, _ = log_c
    semi = tmp_path / "semi.csv"
    semi.write_text(log.read_text().replace(",", ";"))
    out = run_cli(
        "estimate",
        str(semi),
        "--out",
        str(tmp_path / "o.csv"),
        "--model",
        str(model_path),
        "--speed-kmh",
        "60",
    )
    assert out.returncode == 0, out.stderr
    assert "note: read with semicolon as the delimiter" in out.stdout
    assert "ISO 8608 class  C" in out.stdout


def test_estimate_resamples_a_jittery_log(tmp_path, model_path, log_c, run_cli):
    log, _ = log_c
    table = np.genfromtxt(log, delimiter=",", names=True)
    jitter = np.random.default_rng(0).uniform(-0.0005, 0.0005, len(table))
    jitter[0] = 0.0
    table["time"] += jitter
    path = tmp_path / "jitter.csv"
    np.savetxt(
        path,
        np.column_stack([table[n] for n in table.dtype.names]),
        delimiter=",",
        header=",".join(table.dtype.names),
        comments="",
        fmt="%.8g",
    )
    out = run_cli("estimate", str(path), "--out", str(tmp_path / "o.csv"), "--model", str(model_path))
    assert out.returncode == 0, out.stderr
    assert "note: resampled to dt = 0.01 s by linear interpolation" in out.stdout


def _log_lines(log: Path) -> list[str]:
    return log.read_text().splitlines()


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def _set_field(line: str, i: int, value: str) -> str:
    f = line.split(",")
    f[i] = value
    return ",".join(f)


def _bad_logs(tmp: Path, log: Path) -> dict[str, Path]:
    lines = _log_lines(log)
    header, rows = lines[0], lines[1:]
    drop = header.split(",").index("pitch_acc")
    out = {
        "missing-column": _write(
            tmp / "missing.csv",
            [",".join(c for i, c in enumerate(line.split(",")) if i != drop) for line in lines],
        ),
        "nan": _write(tmp / "nan.csv", [header, *rows[:9], _set_field(rows[9], 1, "nan"), *rows[10:]]),
        "unsorted": _write(tmp / "unsorted.csv", [header, *rows[:20], rows[21], rows[20], *rows[22:]]),
        "gap": _write(tmp / "gap.csv", [header, *rows[:1000], *rows[1100:]]),
        "empty": _write(tmp / "empty.csv", []),
        "spaces": _write(tmp / "spaces.csv", [line.replace(",", " ") for line in lines]),
        "no-speed": _write(tmp / "nospeed.csv", [",".join(line.split(",")[:3]) for line in lines]),
    }
    deg = []
    for line in rows:
        f = line.split(",")
        f[2] = f"{float(f[2]) * 57.29578:.8g}"
        deg.append(",".join(f))
    out["deg"] = _write(tmp / "deg.csv", [header, *deg])
    out["short"] = _write(tmp / "short.csv", [header, *rows[:50]])
    return out


@pytest.mark.parametrize(
    ("case", "message"),
    [
        (
            "missing-column",
            "missing column(s) ['pitch_acc']; the model needs time [s] and ['heave_acc', 'pitch_acc']",
        ),
        ("nan", "column 'heave_acc' has 1 empty or NaN/inf cell(s), at line(s) 11"),
        ("unsorted", "time is not increasing — at line 23 it goes back"),
        ("gap", "gap in the time column — 1.01 s between lines 1001 and 1002"),
        ("empty", "is empty: expected a header line"),
        ("spaces", "is not comma-separated; use commas between the columns"),
        ("no-speed", "no speed — the log has no 'speed' column [m/s] and --speed-kmh was not given"),
        ("deg", "is pitch_acc in deg/s² (multiply by π/180)"),
        ("short", "50 samples at dt 0.01 s: u has 50 samples; at least"),
    ],
)
def test_estimate_bad_logs(tmp_path, model_path, log_c, case, message, run_cli):
    path = _bad_logs(tmp_path, log_c[0])[case]
    before = digest(path)
    out_csv = tmp_path / "o.csv"
    args = ("estimate", str(path), "--out", str(out_csv), "--model", str(model_path))
    assert_refused(run_cli(*args), message)
    assert not out_csv.exists()
    assert digest(path) == before


def test_estimate_refuses_to_overwrite_its_input(tmp_path, model_path, log_c, run_cli):
    log = tmp_path / "log.csv"
    log.write_bytes(log_c[0].read_bytes())
    before = digest(log)
    # the same file under another spelling
    other = tmp_path / "sub" / ".." / "log.csv"
    (tmp_path / "sub").mkdir()
    for flag in ("--out", "--json", "--plot"):
        args = ["estimate", str(log), "--out", str(tmp_path / "o.csv"), "--model", str(model_path)]
        if flag == "--out":
            args[3] = str(other)
            message = f"--out {other} is the input LOG; refusing to overwrite it"
        else:  # a .csv is not a JSON file or a figure: refused before anything is read
            args += [flag, str(other)]
            message = f"argument {flag}: {other}: unknown file type '.csv'"
        assert_refused(run_cli(*args), message)
    assert digest(log) == before


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (("--speed-kmh", "-5"), "argument --speed-kmh: must be in [1, 250] km/h, got '-5'"),
        (("--band", "0.5", "0.1"), "band"),
    ],
    ids=["speed", "band"],
)
def test_estimate_bad_options(tmp_path, model_path, log_c, extra, message, run_cli):
    args = ("estimate", str(log_c[0]), "--out", str(tmp_path / "o.csv"), "--model", str(model_path), *extra)
    out = run_cli(*args)
    assert_refused(out, message)


def test_estimate_bad_model_and_missing_log(tmp_path, log_c, run_cli):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    assert_refused(
        run_cli("estimate", str(log_c[0]), "--out", str(tmp_path / "o.csv"), "--model", str(bad)),
        "is not a readable road_env estimator file",
    )
    assert_refused(
        run_cli(
            "estimate", str(log_c[0]), "--out", str(tmp_path / "o.csv"), "--model", str(tmp_path / "none.pt")
        ),
        "does not exist",
    )
    assert_refused(
        run_cli("estimate", str(tmp_path / "nolog.csv"), "--out", str(tmp_path / "o.csv")),
        "log file",
    )


def test_estimate_without_model_uses_the_shipped_default(tmp_path, log_c, run_cli):
    out = run_cli("estimate", str(log_c[0]), "--out", str(tmp_path / "o.csv"))
    assert out.returncode == 0, out.stderr
    assert "ISO 8608 class  C" in out.stdout  # the shipped default recovers the class of the class-C log


def test_evaluate_roughness_quick(tmp_path, run_cli):
    path = tmp_path / "r.json"
    out = run_cli(
        "evaluate-roughness", "--n-per-class", "3", "--methods", "acceleration_spectra", "--json", str(path)
    )
    assert out.returncode == 0, out.stderr
    assert "acceleration_spectra" in out.stdout and "class correct" in out.stdout
    (row,) = json.loads(path.read_text())["rows"]
    assert 0.5 < row["gd_ratio_median"] < 2.0
    assert_refused(run_cli("evaluate-roughness", "--methods", "magic"), "--methods: unknown ['magic']")


# ------------------------------------------------------------------------- the installed console script
# One subprocess per command, through the installed ``road-env`` script: the entry point and the plug-in
# commands it finds, a real process's stdout/stderr (a warning printed on stderr would break the one-line rule)
# and its exit code. Every behaviour is tested in process above; these only prove the wiring.
def test_installed_script_lists_every_subcommand(road_env_script):
    out = road_env_script("--help", timeout=120)
    assert out.returncode == 0, out.stderr
    commands = ("simulate", "bench", "reproduce", "bound", "estimate", "train-estimator", "evaluate")
    for name in (*commands, "measure-defaults", "evaluate-roughness"):
        assert name in out.stdout, name


@pytest.mark.slow
def test_installed_script_simulate(tmp_path, road_env_script):
    path = tmp_path / "s.json"
    out = road_env_script("simulate", "--n-records", "2", "--duration-s", "2", "--json", str(path))
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""
    assert "class B, 60 km/h" in out.stdout  # the defaults
    assert {r["signal"] for r in json.loads(path.read_text())} >= {"heave_acc", "pitch_acc"}


@pytest.mark.slow
def test_installed_script_bound(tmp_path, road_env_script):
    path = tmp_path / "b.json"
    out = road_env_script(
        "bound", "--speed-kmh", "60", "--road-class", "B", "--noise", "0", "--json", str(path)
    )
    assert out.returncode == 0, out.stderr
    (row,) = json.loads(path.read_text())
    assert 0.96 < row["R_max_full"] < 0.98


@pytest.mark.slow
def test_installed_script_reproduce(tmp_path, road_env_script):
    path = tmp_path / "p1.json"
    out = road_env_script("reproduce", "--seeds", "1", "--no-figures", "--json", str(path))
    assert out.returncode == 0, out.stderr
    assert "P1 (paper protocol)" in out.stdout
    assert {r["road_class"] for r in json.loads(path.read_text())} == {"B", "C"}


@pytest.mark.slow
def test_installed_script_estimate(tmp_path, road_env_script, model_path, log_c):
    js = tmp_path / "est.json"
    args = ("estimate", log_c[0], "--out", tmp_path / "est.csv", "--model", model_path, "--json", js)
    out = road_env_script(*args)
    assert out.returncode == 0, out.stderr
    assert "ISO 8608 class  C" in out.stdout
    assert json.loads(js.read_text())["iso_class"] == "C"


@pytest.mark.slow
def test_installed_script_evaluate_roughness(tmp_path, road_env_script):
    path = tmp_path / "r.json"
    args = ("evaluate-roughness", "--n-per-class", "3", "--methods", "acceleration_spectra", "--json", path)
    out = road_env_script(*args)
    assert out.returncode == 0, out.stderr
    (row,) = json.loads(path.read_text())["rows"]
    assert 0.5 < row["gd_ratio_median"] < 2.0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("train-estimator", "--kind", "lstm", "--out", "m.pt"), "invalid choice: 'lstm'"),
        (("evaluate", "--cars", "truck"), "unknown car 'truck'; choose from linear, nonlinear"),
        (("measure-defaults", "--seed", "x"), "argument --seed: must be an integer >= 0, got 'x'"),
    ],
    ids=lambda v: v[0] if isinstance(v, tuple) else None,
)
def test_installed_script_refuses_bad_input_on_one_line(tmp_path, road_env_script, args, message):
    """The commands too slow for a happy path here: a refusal through a real process (exit 2, one line on
    stderr, no traceback, nothing written)."""
    args = tuple(str(tmp_path / a) if a.endswith(".pt") else a for a in args)
    assert_refused(road_env_script(*args, timeout=120), message)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_installed_script_bench_quick(tmp_path, road_env_script):
    path = tmp_path / "bench.json"
    out = road_env_script("bench", "--quick", "--json", str(path), timeout=600)
    assert out.returncode == 0, out.stderr
    figures = json.loads(path.read_text())
    keys = (
        "vec_vs_cartpole_vec",
        "vec_vs_cartpole_vec_cpu",
        "vec_vs_cartpole_vec_process_cpu",
        "vec_vs_cartpole_vec_inline",
        "vec_vs_cartpole_vec_float32",
        "env_vs_cartpole",
        "sim_samples_per_s",
        "sim_samples_per_cpu_s",
        "sim_flop_limit_samples_per_s",
        "sim_memory_limit_samples_per_s",
        "sim_method_flops",
    )
    for key in keys:
        assert figures[key] > 0, key  # figures only: no time is asserted
