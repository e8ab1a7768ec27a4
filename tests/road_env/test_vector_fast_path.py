"""The vector environment's fast paths (road_env.envs.vector, road_env.road.wheels.SynthesisWork): the reused
synthesis buffers give the same roads, the float32 step stays within its stated error of the float64 one, and
the arrays a step hands out are its own."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import road_env  # noqa: F401  (registers the ids)
from road_env.road.gaussian import polar_parts
from road_env.road.synthesis_work import SynthesisWork
from road_env.road.wheels import WheelGeometry, draw_uniforms, road_spectra, speed_plan
from road_env.vehicle import build_model


def test_synthesis_work_buffers_give_the_same_spectra_bit_for_bit():
    geo = WheelGeometry.of(build_model("full"))
    work = SynthesisWork.of(geo, 1280, 8)
    for n, seed, kmh in ((8, 1, 50), (3, 2, 50), (8, 3, 80)):  # reused: fewer records, another speed
        plan = speed_plan(geo, kmh / 3.6 * 0.01, 1280)
        u = draw_uniforms(np.random.default_rng(seed), plan, 2, n)
        gd = np.linspace(1e-6, 256e-6, n)
        fresh = road_spectra(geo, plan, u, gd)
        np.testing.assert_array_equal(road_spectra(geo, plan, u, gd, work=work), fresh)
        re, im = polar_parts(u, plan.std32, work.polar(plan, n))
        ref = polar_parts(u, plan.std32)
        np.testing.assert_array_equal(re, ref[0])
        np.testing.assert_array_equal(im, ref[1])


def test_float32_step_error_is_bounded_against_float64():
    """Same seeds, two precisions, one episode and an autoreset: roads bit for bit; states, observations and
    rewards within 1e-4 of each quantity's RMS (measured: about 1e-5)."""
    kw = {"num_envs": 16, "duration_s": 2.0, "road_class": ("A", "E"), "speed_kmh": 90.0}
    envs = [gym.make_vec("road_env/FullCar-v0", precision=p, **kw) for p in ("float64", "float32")]
    runs = []
    for env in envs:
        obs, info = env.reset(seed=11)
        O, R, X, Q = [obs], [], [info["state"]], [info["road"]]
        for _ in range(env.unwrapped.horizon + 30):  # through the autoreset
            obs, rew, _, _, info = env.step(np.zeros(16, dtype=np.int64))
            O.append(obs)
            R.append(rew)
            X.append(info["state"])
            Q.append(info["road"])
            assert info["state"].dtype == np.float64 and rew.dtype == np.float64
        runs.append([np.array(a) for a in (O, R, X, Q)])
    (o64, r64, x64, q64), (o32, r32, x32, q32) = runs
    np.testing.assert_array_equal(q32, q64)
    for a32, a64 in ((o32, o64), (r32, r64), (x32, x64)):
        rms = np.sqrt(np.mean(a64.astype(float) ** 2, axis=(0, 1)))
        err = np.abs(a32.astype(float) - a64).max(axis=(0, 1))
        assert np.all(err <= 1e-4 * rms), err / rms
        assert np.any(err > 0)  # the float32 path is really taken


def test_step_arrays_are_fresh_and_masks_separate():
    env = gym.make_vec("road_env/QuarterCar-v0", num_envs=4, duration_s=0.1)
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.zeros(4, dtype=np.int64))
    kept = obs.copy()
    info["_road"][:] = False
    assert info["_time"].all() and info["reward_terms"][f"_{env.unwrapped.plant.reward_terms[0]}"].all()
    env.reset(options={"reset_mask": np.array([True, False, False, False])})
    np.testing.assert_array_equal(obs, kept)  # a later reset does not change what a step returned
    obs2, *_ = env.step(np.zeros(4, dtype=np.int64))
    assert not np.shares_memory(obs, obs2)


def test_bad_precision_names_the_choices():
    with pytest.raises(ValueError, match=r"precision must be one of \['float64', 'float32'\], got 'half'"):
        gym.make_vec("road_env/FullCar-v0", num_envs=2, precision="half")


def test_pickled_env_continues_identically_through_resets():
    """The state lives in the step buffers; a copy made by pickling (whose views no longer share memory) must
    still take a reset's new states, on the fast path (all reset) and off it (some reset)."""
    import pickle

    env = gym.make_vec("road_env/HalfCar-v0", num_envs=3, duration_s=0.2).unwrapped
    env.reset(seed=4)
    zero = np.zeros(3, dtype=np.int64)
    for _ in range(5):
        env.step(zero)
    twin = pickle.loads(pickle.dumps(env))
    runs = []
    for e in (env, twin):
        e.reset(seed=9)
        out = [e.step(zero)[0] for _ in range(3)]
        e.reset(seed=[None, 2, None], options={"reset_mask": np.array([False, True, False])})
        runs.append(out + [e.step(zero)[0] for _ in range(3)])
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


def test_precision_is_ignored_off_the_passive_linear_step():
    kw = {"num_envs": 3, "duration_s": 0.1, "control": "semi_active"}
    runs = []
    for p in ("float64", "float32"):
        env = gym.make_vec("road_env/QuarterCar-v0", precision=p, **kw)
        env.reset(seed=1)
        acts = np.random.default_rng(2).uniform(-1, 1, (5, 3, 1)).astype(np.float32)
        runs.append(np.array([env.step(a)[4]["state"] for a in acts]))
    np.testing.assert_array_equal(runs[0], runs[1])
