"""The neural road estimator (linear filter + causal TCN residual), the RMS-scheduled linear bank, and their
training at scale (checkpoint / resume, disjoint seed streams, randomised cars)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from estimators.evaluation.datasets import chunk_seed
from estimators.evaluation.selection import MIX_TAG
from estimators.models import load_estimator
from estimators.models.neural_residual import NeuralResidualEstimator, ResidualTCN
from estimators.models.running import blend_weights
from estimators.models.wiener import WienerEstimator
from estimators.models.wiener_bank import WienerBankEstimator
from estimators.training.residual import CHUNK_OFFSET, ResidualTrainConfig, randomised_car, train_neural
from road_env.simulate import simulate
from road_env.vehicle import FullCarParams, NonlinearFullCarParams

SENSORS = ("heave_acc", "pitch_acc")
SMALL = {"window_s": 0.5, "weighting": "full"}


@pytest.fixture(scope="module")
def records():
    sim = simulate(
        "full", channels=SENSORS, road_class="D", speed_kmh=60.0, duration_s=8.0, n_records=4, seed=3
    )
    return sim.channels, sim.road[..., 0]


def test_default_receptive_field_covers_12_s():
    net = ResidualTCN(6, 8, 7, 3)
    assert net.receptive_field * 0.01 >= 12.0
    f = torch.randn(2, 6, 300)
    assert torch.count_nonzero(net(f)) == 0  # the last layer starts at zero: the residual starts at zero


def test_zero_residual_is_exactly_the_linear_filter(records):
    """With the output layer at zero the estimator is its linear part: it ties the linear filter by
    construction, and the stepper agrees."""
    u, y = records
    est = NeuralResidualEstimator(SENSORS, lag_s=0.05, linear=SMALL, channels=4, n_layers=2, epochs=1)
    est.fit(u[:3], y[:3])
    torch.nn.init.zeros_(est.net_.out.weight)
    torch.nn.init.zeros_(est.net_.out.bias)
    lin = WienerEstimator(SENSORS, lag_s=0.05, **SMALL).fit(u[:3], y[:3])
    np.testing.assert_allclose(est.predict(u[3]), lin.predict(u[3]), rtol=1e-9, atol=1e-12)  # FFT rounding


def test_training_lowers_the_band_loss(records):
    u, y = records
    est = NeuralResidualEstimator(
        SENSORS, lag_s=0.0, linear=SMALL, channels=4, n_layers=3, epochs=6, batch_size=2
    )
    est.fit(u, y)
    assert est.loss_curve_[-1] < est.loss_curve_[0]


def test_causal_at_its_lag(records):
    """Future input beyond the lag changes nothing (to the linear part's FFT rounding); past input does."""
    u, y = records
    est = NeuralResidualEstimator(SENSORS, lag_s=0.1, linear=SMALL, channels=4, n_layers=3, epochs=2).fit(
        u[:3], y[:3]
    )
    rec = u[3].copy()
    p, L = 500, est.lag_steps_
    base = est.predict(rec)
    rec[p + L + 1 :] *= -3.0
    np.testing.assert_allclose(
        est.predict(rec)[: p + 1], base[: p + 1], rtol=1e-9, atol=1e-12
    )  # FFT rounding
    rec = u[3].copy()
    rec[p - 20] += 1.0  # the past does matter
    assert est.predict(rec)[p] != base[p]


def test_bad_settings_name_the_value():
    with pytest.raises(ValueError, match="channels must be an integer >= 1, got 0"):
        NeuralResidualEstimator(channels=0)._validate_params()
    with pytest.raises(ValueError, match="unknown linear settings \\['windw_s'\\]"):
        NeuralResidualEstimator(linear={"windw_s": 2.0})._validate_params()


def test_bank_weights_and_one_bin_is_the_single_filter(records):
    w = blend_weights(np.array([-5.0, 0.0, 0.5, 1.0, 9.0]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(w.sum(-1), 1.0)
    np.testing.assert_allclose(w[:, 0], [1.0, 1.0, 0.5, 0.0, 0.0])
    u, y = records
    bank = WienerBankEstimator(SENSORS, lag_s=0.05, linear=SMALL, n_bins=1).fit(u[:3], y[:3])
    lin = WienerEstimator(SENSORS, lag_s=0.05, **SMALL).fit(u[:3], y[:3])
    np.testing.assert_allclose(bank.predict(u[3]), lin.predict(u[3]), rtol=1e-9, atol=1e-12)  # FFT rounding


def test_randomised_cars_stay_within_the_spread():
    rng = np.random.default_rng(0)
    p = FullCarParams()
    for _ in range(5):
        car = randomised_car(rng, 0.2, nonlinear=False)
        for name in ("m", "Ix", "Iy"):
            assert 0.8 <= getattr(car, name) / getattr(p, name) <= 1.2
        assert all(0.8 <= a / b <= 1.2 for a, b in zip(car.k_susp, p.k_susp, strict=True))
    assert isinstance(randomised_car(rng, 0.2, nonlinear=True), NonlinearFullCarParams)


def test_training_streams_are_disjoint_from_every_held_out_stream():
    cfg = ResidualTrainConfig()
    train = {
        chunk_seed(cfg.seed, "train", CHUNK_OFFSET + i).generate_state(4).tobytes()
        for i in range(len(cfg.chunks))
    }
    held = {chunk_seed(cfg.seed, "test", k).generate_state(4).tobytes() for k in range(0, 200)}
    held |= {chunk_seed(cfg.seed, "test", MIX_TAG + k).generate_state(4).tobytes() for k in range(40)}
    assert not train & held
    assert (
        len(cfg.chunks) * cfg.chunk * cfg.record_s >= 1.5 * 3600
    )  # 1.5 h by default: 1 nonlinear + 0.5 linear


def test_resume_reproduces_uninterrupted_training(tmp_path):
    """An interrupted run resumed from its checkpoint ends where an uninterrupted one does (bitwise)."""
    sim = simulate(
        "full", channels=SENSORS, road_class="C", speed_kmh=60.0, duration_s=16.0, n_records=4, seed=5
    )
    data = (sim.channels, sim.road[..., 0], sim.speed)
    cfg = ResidualTrainConfig(sensors=SENSORS, lag_s=0.0, epochs=3, channels=3, n_layers=2, batch_size=2)
    full, _ = train_neural(cfg, tmp_path / "a.pt", progress=False, data=data)
    none, info = train_neural(cfg, tmp_path / "b.pt", progress=False, data=data, stop_after=1)
    assert none is None and info["epochs_done"] == 1 and (tmp_path / "b.pt.ckpt").exists()
    resumed, _ = train_neural(cfg, tmp_path / "b.pt", progress=False, data=data, resume=True)
    assert not (tmp_path / "b.pt.ckpt").exists()
    assert resumed.loss_curve_ == full.loss_curve_
    np.testing.assert_array_equal(resumed.predict(sim.channels[0]), full.predict(sim.channels[0]))
    loaded = load_estimator(tmp_path / "b.pt")
    np.testing.assert_array_equal(loaded.predict(sim.channels[0]), full.predict(sim.channels[0]))
    other = ResidualTrainConfig(sensors=SENSORS, epochs=4, channels=3, n_layers=2, batch_size=2)
    train_neural(other, tmp_path / "c.pt", progress=False, data=data, stop_after=1)
    with pytest.raises(ValueError, match="other settings"):
        train_neural(cfg, tmp_path / "c.pt", progress=False, data=data, resume=True)


def test_defaults_follow_the_measured_kind(tmp_path, monkeypatch):
    """select_default / default_estimator use the kind selection.json names where it is shipped, else the
    linear filter; an explicit kind overrides it."""
    import json

    from estimators import defaults

    sel = tmp_path / "selection.json"
    monkeypatch.setattr(defaults, "SELECTION", sel)
    assert defaults.best_kind() == "wiener"  # no measurement: the linear filter
    three = ("heave_acc", "roll_acc", "pitch_acc")
    assert isinstance(defaults.select_default(three, speed_scheduled=False), WienerEstimator)
    sel.write_text(json.dumps({"best": "neural"}))
    assert isinstance(defaults.select_default(three, lag="shortest"), NeuralResidualEstimator)
    assert isinstance(defaults.default_estimator(three, 0.0), NeuralResidualEstimator)
    assert isinstance(defaults.default_estimator(three, 0.0, kind="wiener"), WienerEstimator)
    # a lag the neural kind does not ship falls back to the linear filter
    assert isinstance(defaults.default_estimator(three, 0.13), WienerEstimator)
    with pytest.raises(ValueError, match="no shipped bank estimator"):
        defaults.default_estimator(three, 0.13, kind="bank")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["evaluate", "--cars", "truck"], "unknown car 'truck'; choose from linear, nonlinear"),
        (["evaluate", "--baselines", "lstm"], "unknown baseline 'lstm'"),
        (
            ["train-estimator", "--kind", "bank", "--resume", "--out", "{tmp}/b.pt"],
            "no checkpoint; drop --resume",
        ),
        (
            ["train-estimator", "--kind", "bank", "--out", "{tmp}/b.pt", "--bank-out", "{tmp}/c.pt"],
            "--bank-out goes with --kind neural",
        ),
        (["train-estimator", "--kind", "lstm", "--out", "{tmp}/b.pt"], "invalid choice: 'lstm'"),
    ],
)
def test_cli_bad_input_is_one_line(argv, message, tmp_path, capsys):
    from road_env.cli import main

    try:
        code = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and message in err[-1] and "Traceback" not in "".join(err)
