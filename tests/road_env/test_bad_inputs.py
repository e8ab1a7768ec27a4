"""Bad input to the environments and the batch simulation: a clear one-line answer or the right behaviour.

One test per case found by trying the package as a demanding new user would (the estimators' cases are in
``tests/estimators/test_bad_inputs.py``); the property-based suite is ``tests/test_properties.py``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import road_env  # noqa: F401  (registers the ids)
from estimators import RoadEstimateObservation, WienerEstimator
from road_env.simulate import simulate

IDS = ["road_env/FullCar-v0", "road_env/HalfCar-v0", "road_env/QuarterCar-v0", "road_env/QuarterToFullCar-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_episodes_last_duration_s_with_gym_make_and_make_vec(env_id):
    env = gym.make(env_id, duration_s=30.0)
    env.reset(seed=0)
    steps = 0
    while not env.step(0)[3]:
        steps += 1
    assert steps + 1 == 3000
    vec = gym.make_vec(env_id, num_envs=2, duration_s=0.5)
    vec.reset(seed=0)
    assert [vec.step(np.zeros(2, dtype=np.int64))[3].all() for _ in range(50)][-1]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"speed_kmh": 1e-6}, r"speed_kmh must be in \[1, 250\] km/h, got 1e-06"),
        ({"speed_kmh": 0.01}, r"speed_kmh must be in \[1, 250\] km/h, got 0.01"),
        ({"speed_kmh": (10.0, 300.0)}, r"speed_kmh must be in \[1, 250\] km/h, got 300.0"),
        ({"duration_s": 1e6}, r"duration_s must be in \(0, 3600\] s, got 1000000.0"),
        ({"dt": 1.0}, r"dt must be in \[0.0001, 0.1\] s, got 1.0"),
    ],
)
def test_physical_ranges_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("road_env/FullCar-v0", **kwargs)


def test_simulate_checks_ranges_memory_and_repeated_channels():
    with pytest.raises(ValueError, match=r"speed_kmh must be in \[1, 250\] km/h"):
        simulate(speed_kmh=1e-6)
    with pytest.raises(ValueError, match=r"duration_s must be in \(0, 3600\] s"):
        simulate(duration_s=1e6)
    with pytest.raises(ValueError, match=r"would need about .* GiB of memory \(limit 8 GiB\)"):
        simulate(n_records=100_000, duration_s=3600.0)
    with pytest.raises(ValueError, match=r"channels must not repeat a channel"):
        simulate(channels=("heave_acc", "heave_acc"))


def test_window_and_preview_spans_are_bounded():
    with pytest.raises(ValueError, match=r"window_s=100000.0 .* would need about .* GiB"):
        WienerEstimator(("heave_acc", "pitch_acc"), window_s=1e5).new_stats()
    env = gym.make("road_env/FullCar-v0")
    with pytest.raises(ValueError, match=r"preview_s must be None, 'wheelbase' or a time in \(0, 60\] s"):
        RoadEstimateObservation(env, preview_s=1e9)


def test_a_vector_env_too_large_for_memory_is_refused():
    with pytest.raises(ValueError, match=r"sub-environments .* would need about"):
        gym.make_vec("road_env/FullCar-v0", num_envs=10_000, duration_s=3600.0, dt=0.001)
    # refused before the batched spaces are allocated (they would raise numpy's MemoryError)
    with pytest.raises(ValueError, match=r"1000000000000 sub-environments .* would need about"):
        gym.make_vec("road_env/QuarterCar-v0", num_envs=10**12)


@pytest.mark.parametrize("bad", [["0.5"] * 4, np.full(4, 0.5 + 1j), "0.5", [object()] * 4])
def test_string_complex_and_object_actions_are_refused(bad):
    env = gym.make("road_env/FullCar-v0", control="active").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="actions must be real numbers"):
        env.step(bad)
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=2, control="active")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="actions must be real numbers"):
        vec.step(np.array([bad, bad], dtype=object))


def test_the_passive_action_zero_is_the_same_in_the_single_and_the_vector_env():
    env = gym.make("road_env/FullCar-v0").unwrapped
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=1)
    env.reset(seed=3)
    vec.reset(seed=3)
    for zero in (0, 0.0, np.float32(0.0), False):
        o1 = env.step(zero)[0]
        o2 = vec.step(np.array([zero]))[0][0]
        np.testing.assert_array_equal(o1, o2)
    for bad in (1, 0.5, "0"):
        with pytest.raises(ValueError, match="do-nothing action 0"):
            env.step(bad)
        with pytest.raises(ValueError, match="do-nothing action 0"):
            vec.step(np.array([bad]))


def test_stepping_after_close_is_refused():
    env = gym.make("road_env/FullCar-v0")
    env.reset(seed=0)
    env.close()
    with pytest.raises(RuntimeError, match=r"step\(\) called after close\(\)"):
        env.step(0)
    with pytest.raises(RuntimeError, match=r"reset\(\) called after close\(\)"):
        env.reset()
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=2)
    vec.reset(seed=0)
    vec.close()
    with pytest.raises(RuntimeError, match=r"step\(\) called after close\(\)"):
        vec.step(np.zeros(2, dtype=np.int64))


def test_speed_as_a_numpy_array_and_numpy_integer_seeds():
    env = gym.make("road_env/FullCar-v0", speed_kmh=np.array([40.0, 90.0])).unwrapped
    assert env.config.speed_kmh == (40.0, 90.0)
    assert gym.make("road_env/FullCar-v0", speed_kmh=np.float64(70.0)).unwrapped.config.speed_kmh == (
        70.0,
        70.0,
    )
    a = env.reset(seed=np.int64(7))[0]
    b = env.reset(seed=7)[0]
    np.testing.assert_array_equal(a, b)
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=2)
    np.testing.assert_array_equal(vec.reset(seed=np.int32(5))[0], vec.reset(seed=5)[0])
    with pytest.raises(ValueError, match="seed must be None or an integer >= 0"):
        env.reset(seed=-1)


def test_wrapper_refuses_an_estimator_for_another_dt():
    from estimators import default_estimator

    env = gym.make("road_env/FullCar-v0", dt=0.02)
    with pytest.raises(ValueError, match=r"samples at dt=0.01 s but the environment steps at dt=0.02 s"):
        RoadEstimateObservation(env, default_estimator(("heave_acc", "pitch_acc"), 0.5))
    fast = gym.make("road_env/FullCar-v0", speed_kmh=(60.0, 140.0))
    with pytest.raises(
        ValueError, match=r"drives at 60–140 km/h but the WienerEstimator was trained on 30–100"
    ):
        RoadEstimateObservation(fast, default_estimator(("heave_acc", "pitch_acc"), 0.5))
    with pytest.warns(UserWarning, match="no shipped default estimator fits this environment"):
        RoadEstimateObservation(env)  # the default falls back to a Kalman filter at the env's dt
