"""The environments with the nonlinear car: checkers, vector ≡ single across autoreset, the batch simulation's
physics, event flags in ``info``, the semi-active command scaling the damper curve, pickling, bad settings."""

from __future__ import annotations

import os
import pickle
import warnings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import road_env  # noqa: F401  (registers the ids)
from road_env.envs import ENV_IDS, FullCarEnv, HalfCarEnv, QuarterCarEnv
from road_env.simulate import simulate
from road_env.vehicle import FullCarParams, NonlinearFullCarParams, NonlinearQuarterCarParams
from road_env.vehicle.nonlinear_step import EVENT_NAMES

CONTROLS = ("passive", "semi_active", "active")
CASES = [(i, c) for i in ENV_IDS for c in CONTROLS]


def _action(env, rng):
    space = env.action_space
    return (
        0
        if isinstance(space, gym.spaces.Discrete)
        else rng.uniform(-1.2, 1.2, space.shape).astype(np.float32)
    )


@pytest.mark.parametrize(("env_id", "control"), CASES)
def test_checkers_pass_and_info_flags_events(env_id, control):
    env = gym.make(
        env_id, vehicle="nonlinear", control=control, road_class="E", speed_kmh=100.0, duration_s=3.0
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    assert not [w for w in caught if "road_env" in str(w.filename)], [str(w.message) for w in caught]
    obs, info = env.reset(seed=3)
    n_c = env.unwrapped.plant.n_c
    assert all(info[k].shape == (n_c,) and info[k].dtype == bool for k in EVENT_NAMES)
    rng = np.random.default_rng(0)
    seen = dict.fromkeys(EVENT_NAMES, 0)
    for _ in range(300):
        obs, r, _, _, info = env.step(_action(env, rng))
        assert np.isfinite(obs).all() and np.isfinite(r)
        for k in EVENT_NAMES:
            seen[k] += int(info[k].sum())
    assert seen["lift_off"] > 0 and seen["jounce_bumper"] > 0, seen  # class E at 100 km/h


@pytest.mark.parametrize(("env_id", "control"), CASES)
def test_vector_env_equals_single_envs_across_autoreset(env_id, control):
    kw = {"vehicle": "nonlinear", "control": control, "duration_s": 0.2, "road_class": ("C", "E"),
          "speed_kmh": (60.0, 100.0)}  # fmt: skip
    if env_id == "road_env/QuarterToFullCar-v0":
        kw["model"] = "half"
    n = 4
    vec = gym.make_vec(env_id, num_envs=n, **kw)
    singles = [gym.make(env_id, **kw) for _ in range(n)]
    seeds = [10 + 3 * i for i in range(n)]
    vo, vinfo = vec.reset(seed=seeds)
    for i, env in enumerate(singles):
        o, info = env.reset(seed=seeds[i])
        np.testing.assert_allclose(vo[i], o, rtol=1e-5, atol=1e-6)
    rng = np.random.default_rng(9)
    done = [False] * n
    for _ in range(45):  # two autoresets (episodes of 20 steps)
        acts = np.zeros(n, np.int64) if control == "passive" else rng.uniform(-1.2, 1.2, vec.action_space.shape).astype(np.float32)  # fmt: skip
        vo, vr, vterm, vtrunc, vinfo = vec.step(acts)
        for i, env in enumerate(singles):
            if done[i]:
                o, info = env.reset()
                r, term, trunc = 0.0, False, False
            else:
                o, r, term, trunc, info = env.step(acts[i] if control != "passive" else 0)
            done[i] = term or trunc
            np.testing.assert_allclose(vo[i], o, rtol=1e-5, atol=1e-6)
            assert vr[i] == pytest.approx(r, rel=1e-6, abs=1e-12)
            assert vtrunc[i] == trunc and vterm[i] == term
            np.testing.assert_array_equal(vinfo["road"][i], info["road"])
            np.testing.assert_allclose(vinfo["state"][i], info["state"], rtol=1e-7, atol=1e-12)
            for k in EVENT_NAMES:
                np.testing.assert_array_equal(vinfo[k][i], info[k])


@pytest.mark.parametrize(
    ("env_cls", "model"), [(FullCarEnv, "full"), (HalfCarEnv, "half"), (QuarterCarEnv, "quarter")]
)
def test_passive_env_equals_batch_simulation(env_cls, model):
    sensors = ("heave_acc", "speed", "tire_force_LF" if model == "full" else "susp_vel_F" if model == "half" else "tire_defl")  # fmt: skip
    kw = {"sensor_noise": 0.05, "road_class": "D", "speed_kmh": 90.0, "duration_s": 3.0}
    env = env_cls(vehicle="nonlinear", sensors=sensors, **kw)
    obs, info = env.reset(seed=5)
    O, Q = [obs], [info["road"]]
    for _ in range(env.plant.n_steps):
        obs, _, _, _, info = env.step(0)
        O.append(obs)
        Q.append(info["road"])
    res = simulate(model, vehicle="nonlinear", seed=5, channels=sensors, **kw)
    np.testing.assert_array_equal(np.array(Q)[:-1], res.road[0])
    ref = res.channels[0]
    scale = np.abs(ref).max(axis=0)
    np.testing.assert_allclose(np.array(O)[:-1] / scale, ref / scale, rtol=0, atol=2e-7)


@pytest.mark.parametrize(
    ("a", "c_cmd", "tol", "rtol"),
    [
        (-1.0, 500.0, 0.015, 1e-6),  # the reference to 1e-4 of peak (FAST_RTOL in test_nonlinear_integration)
        pytest.param(0.2, 3800.0, 0.005, 1e-8, marks=pytest.mark.slow),
        pytest.param(1.0, 6000.0, 0.005, 1e-8, marks=pytest.mark.slow),
    ],
)
def test_semi_active_command_scales_the_measured_curve(a, c_cmd, tol, rtol):
    """A constant command a is the nonlinear car whose damper curve is scaled to the commanded rate c_cmd
    (−1 → 500, +1 → 6000 N·s/m per damper, linear between): against solve_ivp on that car the largest error
    is 1.1 % of a state's peak at the softest command (the residual damping against the passive linear core
    is largest there) and below 0.3 % elsewhere (class D, 80 km/h)."""
    from tests.road_env.test_nonlinear_integration import Reference

    env = FullCarEnv(
        vehicle="nonlinear", control="semi_active", road_class="D", speed_kmh=80.0, duration_s=1.0
    )
    _, info = env.reset(seed=2)
    X = [info["state"]]
    for _ in range(env.plant.n_steps):
        X.append(env.step(np.full(4, a, np.float32))[4]["state"])
    scaled = NonlinearFullCarParams(linear=FullCarParams(c_susp=(c_cmd,) * 4))
    Xr = Reference("full", scaled).run(env.episode.q, env.plant.dt, X[0], rtol=rtol)
    err = np.abs(np.array(X) - Xr).max(axis=0) / np.abs(Xr).max(axis=0)
    print(f"semi-active a = {a}: largest error {err.max():.4f} of peak")
    assert err.max() < tol, np.round(err, 4)


def test_active_force_acts_on_top_of_the_nonlinear_car():
    """3000 N pushing each body corner up and its wheel down (an internal force: the tires still carry the
    weight) extends every suspension until spring and rebound stop balance it: on the stop, between its 250 N
    and 2200 N points (78–98 mm of extension)."""
    env = FullCarEnv(vehicle="nonlinear", control="active", road_class="A", speed_kmh=30.0, duration_s=2.0)
    env.reset(seed=0)
    for _ in range(150):
        _, _, _, _, info = env.step(np.ones(4, np.float32))
    extension = env.plant.model.D @ info["state"][:7]
    assert info["rebound_stop"].all() and not info["lift_off"].any()
    assert np.all((extension > 0.078) & (extension < 0.098)), extension


@pytest.mark.parametrize("control", CONTROLS)
def test_pickle_round_trip_continues_identically(control):
    env = gym.make(
        "road_env/HalfCar-v0", vehicle="nonlinear", control=control, road_class="E", duration_s=1.0
    )
    env.reset(seed=4)
    rng = np.random.default_rng(1)
    for _ in range(30):
        env.step(_action(env, rng))
    clone = pickle.loads(pickle.dumps(env))
    acts = [_action(env, rng) for _ in range(20)]
    for a in acts:
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


def test_rgb_array_render_with_the_nonlinear_car():
    env = gym.make("road_env/FullCar-v0", vehicle="nonlinear", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(0)
    frame = env.render()
    assert frame.ndim == 3 and frame.dtype == np.uint8
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"vehicle": "nonlinar"}, "'nonlinear'"),
        ({"vehicle": NonlinearQuarterCarParams()}, "NonlinearFullCarParams"),
        ({"vehicle": 3}, "vehicle for the full car"),
    ],
)
def test_bad_vehicle_settings_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("road_env/FullCar-v0", **kwargs)
    # the half and quarter cars take the full car's nonlinear set and reduce it
    assert gym.make("road_env/QuarterCar-v0", vehicle=NonlinearFullCarParams()).unwrapped.plant.nonlinear_model.name == "quarter"  # fmt: skip
