"""Bad input to the estimators and to ``road-env estimate``: each gets a clear one-line answer and loses nothing.

One test per case found by trying the package as a demanding new user would (model files, training data,
logs, output paths); the environments' cases are in ``tests/road_env/test_bad_inputs.py``.
"""

from __future__ import annotations

import errno
import os
import subprocess
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import torch

from estimators import KalmanRoadEstimator, NARXEstimator, WienerEstimator, load_estimator
from estimators.app.logs import read_log
from estimators.models.io import payload_digest
from road_env.simulate import simulate

SENSORS = ("heave_acc", "pitch_acc")


@pytest.fixture
def cli(run_cli):
    """``road-env ARGS`` run in this process (``tests/conftest.py``)."""
    return run_cli


def refused(out: subprocess.CompletedProcess, message: str) -> str:
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert message in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def wiener(wiener_model_path) -> Path:
    """The session's Wiener model file (``tests/conftest.py``)."""
    return wiener_model_path


def _log(path: Path, n: int = 3000, t0: float = 0.0, step: float = 0.01, seed: int = 5, **columns) -> Path:
    sim = simulate("full", channels=SENSORS, road_class="C", speed_kmh=60.0, duration_s=n * 0.01, seed=seed)
    cols = {
        "time": t0 + step * np.arange(n),
        "heave_acc": sim.channels[0, :, 0],
        "pitch_acc": sim.channels[0, :, 1],
    }
    cols["speed"] = np.full(n, 60 / 3.6)
    cols.update(columns)
    rows = np.column_stack(list(cols.values()))
    with open(path, "w") as f:
        f.write(",".join(cols) + "\n")
        for r in rows:
            f.write(",".join(repr(float(v)) for v in r) + "\n")
    return path


# ------------------------------------------------------------------------------------------- model files
def _flip(path: Path, n_bytes: int = 64, seed: int = 0) -> None:
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(seed)
    start = len(data) // 2
    data[start : start + n_bytes] = rng.bytes(n_bytes)
    path.write_bytes(bytes(data))


def test_a_model_file_with_flipped_bytes_is_refused(wiener, tmp_path):
    bad = tmp_path / "flipped.pt"
    bad.write_bytes(wiener.read_bytes())
    _flip(bad)
    with pytest.raises(ValueError, match=r"flipped\.pt (failed its integrity check|is not a readable)"):
        load_estimator(bad)


def _reseal(path: Path, edit) -> None:
    payload = torch.load(path, weights_only=True)
    edit(payload)
    payload["sha256"] = payload_digest(payload["kind"], payload["meta_json"], payload["tensors"])
    torch.save(payload, path)


def test_metadata_that_disagrees_with_the_tensors_is_refused_at_load(wiener, tmp_path):
    import json

    bad = tmp_path / "three.pt"
    bad.write_bytes(wiener.read_bytes())

    def three_sensors(payload):
        meta = json.loads(payload["meta_json"])
        meta["params"]["sensors"] = ["heave_acc", "pitch_acc", "roll_acc"]
        meta["state"]["n_inputs"] = 3
        payload["meta_json"] = json.dumps(meta)

    _reseal(bad, three_sensors)
    with pytest.raises(
        ValueError, match=r"three\.pt holds an incomplete or inconsistent WienerEstimator: coef has"
    ):
        load_estimator(bad)


def test_unknown_metadata_keys_name_the_file(wiener, tmp_path):
    import json

    bad = tmp_path / "extra.pt"
    bad.write_bytes(wiener.read_bytes())

    def extra(payload):
        meta = json.loads(payload["meta_json"])
        meta["params"]["flux_capacitor"] = 1
        payload["meta_json"] = json.dumps(meta)

    _reseal(bad, extra)
    with pytest.raises(ValueError, match=r"extra\.pt: unknown WienerEstimator settings \['flux_capacitor'\]"):
        load_estimator(bad)


def test_nan_coefficients_are_refused_on_save_and_on_load(wiener, tmp_path):
    est = load_estimator(wiener)
    est.coef_ = est.coef_.copy()
    est.coef_[0, 0, 3] = np.nan
    with pytest.raises(ValueError, match=r"parameters \['coef'\] hold NaN or inf"):
        est.save(tmp_path / "nan.pt")
    assert not (tmp_path / "nan.pt").exists()
    bad = tmp_path / "nan2.pt"
    bad.write_bytes(wiener.read_bytes())
    _reseal(bad, lambda p: p["tensors"]["coef"].__setitem__((0, 0, 3), float("nan")))
    with pytest.raises(ValueError, match=r"nan2\.pt holds NaN or inf in the parameters \['coef'\]"):
        load_estimator(bad)


# ------------------------------------------------------------------------------------------ training data
def test_non_finite_training_data_is_refused():
    u = np.random.default_rng(0).standard_normal((3000, 2))
    y = np.sin(np.arange(3000) * 0.01)
    u_nan = u.copy()
    u_nan[1234, 1] = np.nan
    with pytest.raises(ValueError, match="u contains NaN or inf, first at sample 1234"):
        WienerEstimator(SENSORS, window_s=1.0, weighting="full").fit(u_nan, y)
    y_inf = y.copy()
    y_inf[99] = np.inf
    with pytest.raises(ValueError, match="y contains NaN or inf, first at sample 99"):
        WienerEstimator(SENSORS, window_s=1.0, weighting="full").fit(u, y_inf)


def test_wiener_on_all_zero_input_says_so():
    with pytest.raises(ValueError, match="carry no signal"):
        WienerEstimator(SENSORS, window_s=1.0, weighting="full").fit(np.zeros((3000, 2)), np.zeros(3000))


@pytest.mark.parametrize("speed", [float("nan"), -1.0, 0.0])
def test_wiener_refuses_a_non_physical_speed(speed):
    u = np.random.default_rng(0).standard_normal((3000, 2))
    with pytest.raises(ValueError, match=r"speed must be > 0 \[m/s\]"):
        WienerEstimator(SENSORS, window_s=1.0).fit(u, u[:, 0], speed=speed)


def test_a_lag_that_is_not_a_whole_number_of_samples_is_refused():
    for est in (WienerEstimator(SENSORS, lag_s=0.005), NARXEstimator(dt=0.01, lag_s=0.005)):
        with pytest.raises(ValueError, match=r"lag_s=0\.005 s is not a whole number of samples of dt=0\.01"):
            est.fit(np.zeros((500, 2)), np.zeros(500))


def test_sensors_given_as_one_string_is_refused():
    with pytest.raises(
        ValueError, match=r"sensors must be a sequence of channel names, got the string 'heave_acc'"
    ):
        WienerEstimator(sensors="heave_acc").fit(np.zeros((500, 1)), np.zeros(500))


@pytest.mark.parametrize("speed", [float("nan"), -60.0, float("inf"), 0.5, 300.0])
def test_kalman_refuses_a_speed_outside_the_library_range(speed):
    with pytest.raises(ValueError, match=r"speed_kmh must be in \[1, 250\] km/h"):
        KalmanRoadEstimator(speed_kmh=speed).fit()


def test_kalman_saves_and_loads(tmp_path):
    est = KalmanRoadEstimator(lag_s=0.1).fit()
    loaded = load_estimator(est.save(tmp_path / "k.pt"))
    u = simulate("full", channels=SENSORS, duration_s=3.0, seed=1).channels[0]
    np.testing.assert_array_equal(loaded.predict(u), est.predict(u))


# ---------------------------------------------------------------------------------------------------- logs
def test_epoch_timestamps_are_written_losslessly(wiener, tmp_path, cli):
    log = _log(tmp_path / "epoch.csv", t0=1.7e9)
    out = tmp_path / "o.csv"
    assert cli("estimate", str(log), "--out", str(out), "--model", str(wiener)).returncode == 0
    t = np.loadtxt(out, delimiter=",", skiprows=1, usecols=0)
    assert len(np.unique(t)) == 3000
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-6)  # float64 resolves 2.4e-7 s at 1.7e9 s


@pytest.mark.parametrize(
    ("step", "unit"), [(10.0, "milliseconds"), (1e4, "microseconds"), (1e7, "nanoseconds")]
)
def test_time_in_other_units_is_named(tmp_path, step, unit):
    log = _log(tmp_path / "ms.csv", n=400, step=step)
    with pytest.raises(ValueError, match=f"looks like {unit}"):
        read_log(log, SENSORS)


def test_an_all_zero_column_is_refused(tmp_path):
    log = _log(tmp_path / "zero.csv", n=400, pitch_acc=np.zeros(400))
    with pytest.raises(ValueError, match=r"column 'pitch_acc' is constant \(0\) over the whole log"):
        read_log(log, SENSORS)


def test_a_spike_is_flagged_with_its_line(tmp_path):
    heave = simulate("full", channels=SENSORS, duration_s=4.0, seed=5).channels[0, :, 0].copy()
    heave[123] = 200.0
    log = _log(tmp_path / "spike.csv", n=400, heave_acc=heave)
    notes = read_log(log, SENSORS).notes
    assert any("heave_acc has 1 sample(s) beyond 20× its robust RMS" in n and "line 125" in n for n in notes)


def test_numbers_with_underscores_are_refused(tmp_path):
    log = _log(tmp_path / "u.csv", n=100)
    lines = log.read_text().splitlines()
    lines[7] = lines[7].replace(lines[7].split(",")[1], "1_000", 1)
    log.write_text("\n".join(lines) + "\n")
    with pytest.raises(
        ValueError, match=r"line 8, column 'heave_acc': '1_000' is not a number \(no underscores"
    ):
        read_log(log, SENSORS)


def test_utf16_logs_and_an_excel_sep_line_are_read(tmp_path):
    log = _log(tmp_path / "plain.csv", n=300)
    text = log.read_text().replace(",", ";")
    (tmp_path / "u16.csv").write_text(text, encoding="utf-16")
    (tmp_path / "sep.csv").write_text("sep=;\n" + text)
    ref = read_log(log, SENSORS)
    for name in ("u16.csv", "sep.csv"):
        got = read_log(tmp_path / name, SENSORS)
        np.testing.assert_array_equal(got.columns["heave_acc"], ref.columns["heave_acc"])


def test_a_folder_or_dash_as_the_log_is_explained(tmp_path):
    with pytest.raises(ValueError, match="is a folder"):
        read_log(tmp_path, SENSORS)
    with pytest.raises(ValueError, match="standard input is not supported"):
        read_log("-", SENSORS)


def test_a_large_log_costs_a_few_times_its_size(tmp_path):
    log = _log(tmp_path / "big.csv", n=200_000)
    size = log.stat().st_size
    tracemalloc.start()
    read_log(log, SENSORS, ("speed",), dt=0.01)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 5 * size, peak / size


# ---------------------------------------------------------------------------------------- estimate outputs
@pytest.mark.parametrize(
    ("flag", "value", "message"),
    [
        ("--out", "DIR", "is a folder; give a file name inside it"),
        ("--out", "-", "writing to standard output is not supported"),
        ("--out", "FILE/o.csv", "is a file, not a folder"),
        ("--json", "RO/s.json", "is not writable"),
        ("--plot", "p.gif", "unknown file type '.gif'"),
    ],
)
def test_bad_output_paths_are_refused_before_any_work(wiener, tmp_path, flag, value, message, cli):
    if os.geteuid() == 0 and value.startswith("RO"):
        pytest.skip("root writes into read-only folders")
    log = _log(tmp_path / "log.csv", n=2000)
    (tmp_path / "FILE").write_text("x")
    (tmp_path / "RO").mkdir()
    (tmp_path / "RO").chmod(0o500)
    value = value if value == "-" else str(tmp_path / value.replace("DIR", ""))
    args = ["estimate", str(log), "--out", str(tmp_path / "o.csv"), "--model", str(wiener)]
    if flag == "--out":
        args[3] = value
    else:
        args += [flag, value]
    refused(cli(*args), message)
    assert not (tmp_path / "o.csv").exists()


def test_a_full_disk_while_writing_leaves_no_output(wiener, tmp_path, capsys, monkeypatch):
    import road_env.cli as core

    log = _log(tmp_path / "log.csv", n=2000)
    real_dump = core.json.dump

    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "s.json"))

    monkeypatch.setattr(core.json, "dump", full_disk)
    out, js = tmp_path / "o.csv", tmp_path / "s.json"
    rc = core.main(["estimate", str(log), "--out", str(out), "--json", str(js), "--model", str(wiener)])
    monkeypatch.setattr(core.json, "dump", real_dump)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "No space left on device" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]  # no CSV, no JSON, no temporary file


def test_plot_honours_its_extension(wiener, tmp_path, cli):
    pytest.importorskip("matplotlib")
    log = _log(tmp_path / "log.csv", n=2000)
    for name, magic in (("f.pdf", b"%PDF"), ("f.svg", b"<?xml"), ("f.png", b"\x89PNG")):
        args = ["estimate", str(log), "--out", str(tmp_path / "o.csv"), "--model", str(wiener)]
        assert cli(*args, "--plot", str(tmp_path / name)).returncode == 0
        assert (tmp_path / name).read_bytes().startswith(magic)


def test_a_band_beyond_nyquist_is_refused(wiener, tmp_path, cli):
    log = _log(tmp_path / "log.csv", n=2000)
    args = [
        "estimate",
        str(log),
        "--out",
        str(tmp_path / "o.csv"),
        "--model",
        str(wiener),
        "--band",
        "0.1",
        "9",
    ]
    refused(cli(*args), "HI is above the profile's Nyquist frequency")


def test_speeds_outside_the_training_range_get_a_note(tmp_path, cli):
    log = _log(tmp_path / "fast.csv", n=3000, speed=np.full(3000, 130 / 3.6))
    out = cli("estimate", str(log), "--out", str(tmp_path / "o.csv"))
    assert out.returncode == 0, out.stderr
    assert "outside the model's training range 30–100 km/h" in out.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ("train-estimator", "--out", "m.pt", "--speeds", "30"),
            "argument --speeds: expected two numbers low,high",
        ),
        (
            ("train-estimator", "--out", "m.pt", "--seed", "-1"),
            "argument --seed: must be an integer >= 0, got '-1'",
        ),
        (
            ("simulate", "--channels", "heave_acc,heave_acc"),
            "argument --channels: 'heave_acc,heave_acc' repeats",
        ),
    ],
)
def test_bad_options_name_the_flag(tmp_path, args, message, cli):
    args = tuple(str(tmp_path / a) if a.endswith(".pt") else a for a in args)
    refused(cli(*args), message)
