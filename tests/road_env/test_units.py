"""One boundary for units and ranges: the parameter table, the lag rule and the km/h → m/s conversion."""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np
import pytest

import road_env  # noqa: F401  (registers the ids)
from road_env.cli_types import param_type
from road_env.envs.config import EnvConfig
from road_env.envs.episodes import draw_class_and_speed, parse_reset_options
from road_env.validation import PARAMETER_CONSTRAINTS, check_param, kmh_to_m_s, lag_steps


@pytest.mark.parametrize(
    ("lag_s", "dt", "steps"),
    [(0.0, 0.01, 0), (0.0, None, 0), (0.5, 0.01, 50), (0.07, 0.01, 7), (0.13, 0.01, 13), (0.3, 0.1, 3)],
)
def test_lag_steps_accepts_whole_numbers_of_steps(lag_s, dt, steps):
    assert lag_steps(lag_s, dt) == steps


@pytest.mark.parametrize(
    ("lag_s", "dt", "match"),
    [
        (-0.01, 0.01, r"lag_s must be a finite number >= 0 \[s\], got -0.01"),
        (float("nan"), 0.01, r"lag_s must be a finite number >= 0"),
        (0.005, 0.01, r"lag_s=0.005 s is not a whole number of samples of dt=0.01 s; .* e.g. 0 s or 0.01 s"),
        (0.125, 0.01, r"lag_s=0.125 s .* e.g. 0.12 s or 0.13 s"),
        (0.1, None, r"lag_s=0.1 s needs the sample interval dt"),
        (0.1, 0.0, r"dt must be finite and > 0 \[s\], got 0.0"),
        ("soon", 0.01, r"lag_s must be a number >= 0 \[s\], got 'soon'"),
    ],
)
def test_lag_steps_refuses_negative_and_fractional_lags_in_one_line(lag_s, dt, match):
    with pytest.raises(ValueError, match=match) as info:
        lag_steps(lag_s, dt)
    assert "\n" not in str(info.value)


def test_every_lag_consumer_follows_the_one_rule():
    from estimators.models.base import lag_in_samples
    from estimators.streaming import TrueRoadObservation, TrueRoadVectorObservation
    from estimators.streaming.protocol import estimator_lag_steps

    class Foreign:  # an estimator with only predict, lag_s and dt
        lag_s, dt = 0.05, 0.01

        def predict(self, u):
            return u[:, 0]

    assert lag_in_samples(0.13, 0.01) == 13
    assert estimator_lag_steps(Foreign()) == 5
    Foreign.dt = None
    with pytest.raises(ValueError, match="needs the sample interval dt"):  # no silent default dt
        estimator_lag_steps(Foreign())
    env = gym.make("road_env/FullCar-v0", duration_s=1.0)
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=2, duration_s=1.0)
    for wrap, e in ((TrueRoadObservation, env), (TrueRoadVectorObservation, vec)):
        assert wrap(e, lag_s=0.05)._features.delay == 5
        for bad, match in ((-0.01, ">= 0"), (0.015, "not a whole number of samples")):
            with pytest.raises(ValueError, match=match):
                wrap(e, lag_s=bad)
    vec.close()


def test_shipped_estimators_have_lags_the_rule_accepts():
    from estimators.defaults import SHIPPED_DIR
    from estimators.models import load_estimator

    files = sorted(SHIPPED_DIR.glob("*.pt"))
    assert files
    for path in files:
        est = load_estimator(path)
        assert lag_steps(est.lag_s, est.dt) == est.lag_steps_, path.name


def test_cli_and_library_share_one_range():
    speed = param_type("speed_kmh")
    assert speed("1") == 1.0 and speed("250") == 250.0
    for text in ("0.5", "0", "251", "nan", "fast"):
        with pytest.raises(argparse.ArgumentTypeError):
            speed(text)
        with pytest.raises(ValueError, match=r"speed_kmh must be"):
            EnvConfig(speed_kmh=float(text) if text != "fast" else text)
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be in \[1, 250\] km/h, got '0.5'"):
        speed("0.5")
    for name, interval in PARAMETER_CONSTRAINTS.items():
        with pytest.raises(ValueError) as info:
            check_param(name, -1e9)
        assert str(interval) in str(info.value) and name in str(info.value)


def test_km_h_converts_once_at_the_config_and_the_reset_options():
    cfg = EnvConfig(speed_kmh=(30.0, 90.0))
    assert cfg.speed_range == (30.0 / 3.6, 90.0 / 3.6)
    keywords = EnvConfig.keys()
    assert "speed_range" not in keywords and "speed_kmh" in keywords
    assert parse_reset_options({"speed_kmh": 72.0}) == (None, 20.0)
    with pytest.raises(ValueError, match=r"reset option speed_kmh must be in \[1, 250\] km/h, got 0.5"):
        parse_reset_options({"speed_kmh": 0.5})
    rng = np.random.default_rng(3)
    cls, v = draw_class_and_speed(rng, cfg, None, None)
    assert cls == "B" and 30.0 / 3.6 <= v <= 90.0 / 3.6
    assert draw_class_and_speed(rng, EnvConfig(), None, None)[1] == kmh_to_m_s(60.0)
    env = gym.make("road_env/FullCar-v0", duration_s=1.0, speed_kmh=(30.0, 90.0))
    _, info = env.reset(seed=1, options={"speed_kmh": 36.0})
    assert info["speed"] == 10.0


@pytest.mark.parametrize("noise", [1.5, 1e6, math.inf])
def test_sensor_noise_beyond_a_0_db_signal_to_noise_ratio_is_refused(noise):
    """The observations would be mostly noise, and beyond ~500× the RMS they clip at the observation bounds."""
    with pytest.raises(ValueError, match=r"sensor_noise must be in \[0, 1\] fraction of channel RMS"):
        EnvConfig(sensor_noise=noise)
    EnvConfig(sensor_noise=1.0)
