"""The Gymnasium environments: API checkers, determinism, pickling, vector ≡ single, physics ≡ batch
simulation, the semi-active scheme against solve_ivp, long runs, rendering, bad input (``docs/extending.md``)."""

from __future__ import annotations

import os
import pickle
import warnings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # if pygame is installed, check_env may open a window

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_reset_passive_checker, env_step_passive_checker
from gymnasium.wrappers import (
    ClipAction,
    FlattenObservation,
    NormalizeObservation,
    RecordEpisodeStatistics,
    RescaleAction,
    TimeAwareObservation,
)
from scipy.integrate import solve_ivp

import road_env  # noqa: F401  (registers the ids)
from road_env.envs import (
    ENV_IDS,
    FullCarEnv,
    FullCarVectorEnv,
    HalfCarEnv,
    QuarterCarEnv,
    QuarterToFullCarEnv,
    RoadVectorEnv,
    valid_sensors,
)
from road_env.envs.base import HAS_PYGAME
from road_env.simulate import simulate
from road_env.spectral import channel_rms
from road_env.vehicle import FullCarParams, HalfCarParams, QuarterCarParams

IDS = list(ENV_IDS)
CONTROLS = ("passive", "semi_active", "active")
CASES = [(i, c) for i in IDS for c in CONTROLS]
MODEL_OF = {
    "road_env/FullCar-v0": "full",
    "road_env/HalfCar-v0": "half",
    "road_env/QuarterCar-v0": "quarter",
    "road_env/QuarterToFullCar-v0": "full",
}
N_CORNERS = {"full": 4, "half": 2, "quarter": 1}


def make(env_id: str, control: str = "passive", **kw):
    return gym.make(env_id, control=control, **kw)


def actions_for(env, n: int, seed: int = 0) -> list:
    """A reproducible action sequence, including out-of-range values for the continuous modes."""
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        return [0] * n
    rng = np.random.default_rng(seed)
    return list(rng.uniform(-1.3, 1.3, (n, *space.shape)).astype(np.float32))


def rollout(env, actions, seed: int):
    """Observations, rewards, flags and road of a rollout that resets (unseeded) after each episode end."""
    obs, info = env.reset(seed=seed)
    out_obs, out_rew, out_road, ends = [obs], [], [info["road"]], 0
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out_obs.append(obs)
        out_rew.append(r)
        out_road.append(info["road"])
        if term or trunc:
            ends += 1
            obs, info = env.reset()
            out_obs.append(obs)
            out_road.append(info["road"])
    return np.array(out_obs), np.array(out_rew), np.array(out_road), ends


# -------------------------------------------------------------------------------- registration
def test_ids_registered_with_limits_and_vector_entry_points():
    for env_id in IDS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps is None  # the envs truncate themselves after duration_s / dt steps
        assert spec.vector_entry_point is not None
    assert isinstance(gym.make("road_env/FullCar-v0").unwrapped, FullCarEnv)
    assert isinstance(gym.make("road_env/HalfCar-v0").unwrapped, HalfCarEnv)
    assert isinstance(gym.make("road_env/QuarterCar-v0").unwrapped, QuarterCarEnv)
    fam = gym.make("road_env/QuarterToFullCar-v0", model="half").unwrapped
    assert isinstance(fam, QuarterToFullCarEnv) and fam.plant.model.name == "half"
    assert gym.make("road_env/QuarterToFullCar-v0").unwrapped.plant.model.name == "full"
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=2)
    assert isinstance(vec.unwrapped, FullCarVectorEnv)
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


# -------------------------------------------------------------------------------- checkers
@pytest.mark.parametrize(("env_id", "control"), CASES)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id, control):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make(env_id, control, render_mode="rgb_array")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
        env.close()
    assert [str(w.message) for w in caught] == []


OBS_WRAPPERS = [FlattenObservation, NormalizeObservation, RecordEpisodeStatistics, TimeAwareObservation]
ACT_WRAPPERS = [ClipAction, lambda e: RescaleAction(e, np.float32(-2.0), np.float32(2.0))]


@pytest.mark.parametrize(("env_id", "control"), CASES)
def test_under_common_wrappers(env_id, control):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    wrappers = OBS_WRAPPERS + (ACT_WRAPPERS if control != "passive" else [])
    for wrap in wrappers:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # wrappers that read spec.max_episode_steps (TimeAwareObservation) need it passed to make: no
            # limit is registered, as the envs truncate themselves after duration_s / dt steps
            env = wrap(make(env_id, control, duration_s=0.3, max_episode_steps=30))
            env_reset_passive_checker(env)
            env_step_passive_checker(env, env.action_space.sample())
            env.action_space.seed(0)
            obs, info = env.reset(seed=1)
            n = 0
            while True:
                obs, r, term, trunc, info = env.step(env.action_space.sample())
                n += 1
                assert obs in env.observation_space and np.isfinite(r) and not term
                if trunc:
                    break
            assert n == 30
            if wrap is RecordEpisodeStatistics:
                assert info["episode"]["l"] == 30
            if wrap in OBS_WRAPPERS and wrap is not NormalizeObservation:
                sb3_check_env(env)
            # two fresh wrapped copies with the same seed and actions agree
            a = wrap(make(env_id, control, duration_s=0.3, max_episode_steps=30))
            b = wrap(make(env_id, control, duration_s=0.3, max_episode_steps=30))
            acts = actions_for(a, 40)
            np.testing.assert_array_equal(rollout(a, acts, 3)[0], rollout(b, acts, 3)[0])
        assert [str(w.message) for w in caught] == [], wrap


# -------------------------------------------------------------------------------- determinism
@pytest.mark.parametrize(("env_id", "control"), CASES)
def test_same_seed_identical_different_seeds_differ(env_id, control):
    n = 10_000 if control != "semi_active" else 2_500
    a, b, c = make(env_id, control), make(env_id, control), make(env_id, control)
    acts = actions_for(a, n)
    oa, ra, qa, ends = rollout(a, acts, 42)
    ob, rb, qb, _ = rollout(b, acts, 42)
    oc, _, qc, _ = rollout(c, acts[:200], 43)
    assert ends == n // 1250
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(ra, rb)
    np.testing.assert_array_equal(qa, qb)
    assert np.isfinite(oa).all() and np.isfinite(ra).all()
    assert not np.allclose(qa[:200], qc[:200]) and not np.allclose(oa[1:200], oc[1:200])


@pytest.mark.parametrize(("env_id", "control"), CASES)
def test_pickle_round_trip_continues_identically(env_id, control):
    env = make(env_id, control, duration_s=0.5)
    acts = actions_for(env, 200, seed=5)
    env.reset(seed=11)
    for a in acts[:37]:
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    for a in acts[37:]:  # crosses episode ends: the unseeded resets draw from the pickled generator
        o1, r1, te1, tr1, i1 = env.step(a)
        o2, r2, te2, tr2, i2 = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and te1 == te2 and tr1 == tr2
        np.testing.assert_array_equal(i1["road"], i2["road"])
        if tr1:
            np.testing.assert_array_equal(env.reset()[0], clone.reset()[0])


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("control", ["semi_active", "active"])
def test_out_of_range_actions_act_as_the_bound(env_id, control):
    a, b = make(env_id, control), make(env_id, control)
    a.reset(seed=2)
    b.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(50):
        wild = rng.uniform(-5, 5, a.action_space.shape).astype(np.float32)
        oa, ra, *_ = a.step(wild)
        ob, rb, *_ = b.step(np.clip(wild, -1, 1))
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb


def test_passive_action_space_and_do_nothing_equivalences():
    passive = FullCarEnv(duration_s=1.0)
    assert passive.action_space == gym.spaces.Discrete(1)
    semi, active = (
        FullCarEnv(duration_s=1.0, control="semi_active"),
        FullCarEnv(duration_s=1.0, control="active"),
    )
    # the semi-active action that commands the paper's dampers, and zero actuator force, are the passive car
    c = np.array(FullCarParams().c_susp)
    a_semi = 2 * (c - 500.0) / 5500.0 - 1
    o_p, _ = passive.reset(seed=4)
    o_s, _ = semi.reset(seed=4)
    active.reset(seed=4)
    for _ in range(100):
        o_p, r_p, *_, i_p = passive.step(np.int64(0))
        o_s, r_s, *_, i_s = semi.step(a_semi)
        _, r_a, *_, i_a = active.step(np.zeros(4, np.float32))
        np.testing.assert_allclose(i_s["state"], i_p["state"], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(i_a["state"], i_p["state"], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(o_s, o_p, rtol=1e-5, atol=1e-7)
        assert r_s == pytest.approx(r_p, rel=1e-8) and r_a == pytest.approx(r_p, rel=1e-8)
    passive.reset()
    with pytest.raises(ValueError, match="do-nothing action 0"):
        passive.step(1)
    with pytest.raises(ValueError, match="do-nothing action 0"):
        passive.step(np.array([0, 0]))


def test_reset_options():
    env = make("road_env/FullCar-v0", road_class=("A", "B"), speed_kmh=(40, 80))
    _, info = env.reset(seed=0, options={"road_class": "D", "speed_kmh": 100.0})
    assert info["road_class"] == "D" and info["speed"] == pytest.approx(100 / 3.6)
    env.reset(options={})
    for bad, match in [
        ({"foo": 1}, r"unknown reset option.*'foo'.*valid options: \['road_class', 'speed_kmh'\]"),
        ({"road_class": "Z"}, "unknown ISO 8608 road class 'Z'"),
        ({"speed_kmh": -5}, r"speed_kmh must be in \[1, 250\] km/h"),
        ({"speed_kmh": "fast"}, "must be a real number"),
    ]:
        with pytest.raises(ValueError, match=match):
            env.reset(options=bad)
    with pytest.raises(ValueError, match="reset options must be a dict"):
        env.reset(options=["road_class"])


# -------------------------------------------------------------------------------- info, episodes
@pytest.mark.parametrize(("env_id", "control"), CASES)
def test_info_contents_and_episode_end(env_id, control):
    env = make(env_id, control, duration_s=0.5, speed_kmh=72.0)
    model = MODEL_OF[env_id]
    n_c = N_CORNERS[model]
    n_dof = {"full": 7, "half": 4, "quarter": 2}[model]
    obs, info = env.reset(seed=0)
    assert set(info) == {"road", "time", "distance", "speed", "road_class", "state"}
    assert info["road"].shape == (n_c,) and info["state"].shape == (2 * n_dof,)
    assert info["time"] == 0.0 and info["distance"] == 0.0 and info["speed"] == pytest.approx(20.0)
    acts = actions_for(env, 50)
    for k, a in enumerate(acts, start=1):
        obs, r, term, trunc, info = env.step(a)
        assert obs.dtype == np.float32 and obs in env.observation_space
        assert not term and trunc == (k == 50)
        assert info["time"] == pytest.approx(k * 0.01) and info["distance"] == pytest.approx(20.0 * k * 0.01)
        assert info["road_class"] == "B" and info["road"].shape == (n_c,)
        assert r == pytest.approx(-sum(info["reward_terms"].values()), rel=1e-12)
        assert r <= 0
    with pytest.raises(RuntimeError, match="call reset"):
        env.unwrapped.step(acts[0])


def test_road_class_tuple_and_speed_range_are_drawn_per_episode():
    env = make("road_env/HalfCar-v0", road_class=("A", "C", "E"), speed_kmh=(30.0, 90.0),
               sensors=("speed", "heave_acc"), duration_s=0.1)  # fmt: skip
    seen_cls, seen_v = set(), []
    env.reset(seed=0)
    for _ in range(30):
        obs, info = env.reset()
        seen_cls.add(info["road_class"])
        seen_v.append(info["speed"])
        assert obs[0] == np.float32(info["speed"])
    assert seen_cls == {"A", "C", "E"}
    assert 30 / 3.6 <= min(seen_v) < max(seen_v) <= 90 / 3.6


@pytest.mark.parametrize("env_id", ["road_env/QuarterCar-v0", "road_env/FullCar-v0"])
def test_episodes_last_duration_s_for_any_duration(env_id):
    for duration, steps in ((15.0, 1500), (0.25, 25)):
        env = make(env_id, duration_s=duration)
        env.reset(seed=0)
        truncated = [env.step(0)[3] for _ in range(steps)]
        assert truncated[-1] and not any(truncated[:-1])
    vec = gym.make_vec(env_id, num_envs=3, duration_s=15.0)
    vec.reset(seed=0)
    truncated = [vec.step(np.zeros(3, dtype=np.int64))[3].all() for _ in range(1500)]
    assert truncated[-1] and not any(truncated[:-1])


def test_sensor_noise_std_is_fraction_of_channel_rms():
    sensors = ("heave_acc", "speed", "pitch_acc")
    env = FullCarEnv(sensor_noise=0.05, sensors=sensors, road_class="C", speed_kmh=70)
    env.reset(seed=0)
    res = simulate("full", sensor_noise=0.05, channels=sensors, road_class="C", speed_kmh=70, duration_s=0.1)
    np.testing.assert_array_equal(env.episode.noise_std, res.noise_std[0])  # the batch simulation's numbers
    rms = channel_rms(env.plant.model, ("heave_acc", "pitch_acc"), 256e-6, 70 / 3.6)
    np.testing.assert_allclose(env.episode.noise_std, [0.05 * rms[0], 0.0, 0.05 * rms[1]], rtol=1e-12)
    ranged = FullCarEnv(sensor_noise=0.05, road_class="C", speed_kmh=(40, 100))
    for seed in range(3):
        ranged.reset(seed=seed)
        v = ranged.episode.speed
        exact = 0.05 * channel_rms(ranged.plant.model, ("heave_acc", "pitch_acc"), 256e-6, v)
        np.testing.assert_allclose(ranged.episode.noise_std, exact, rtol=1e-7)


# -------------------------------------------------------------------------------- vector ≡ single
@pytest.mark.parametrize(("env_id", "control"), CASES)
@pytest.mark.parametrize("num_envs", [1, 8])
def test_vector_env_equals_single_envs_across_autoreset(env_id, control, num_envs):
    # one car: a speed range; eight: one speed, so their roads come from one batched sampler call
    speed = (40.0, 90.0) if num_envs == 1 else 60.0
    kw = {"control": control, "duration_s": 0.2, "road_class": ("B", "C"), "speed_kmh": speed}
    if env_id == "road_env/QuarterToFullCar-v0":
        kw["model"] = "half"
    vec = gym.make_vec(env_id, num_envs=num_envs, **kw)
    assert isinstance(vec.unwrapped, RoadVectorEnv)
    singles = [gym.make(env_id, **kw) for _ in range(num_envs)]
    seeds = [100 + 7 * i for i in range(num_envs)]
    vo, vinfo = vec.reset(seed=seeds)
    for i, env in enumerate(singles):
        o, info = env.reset(seed=seeds[i])
        np.testing.assert_allclose(vo[i], o, rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(vinfo["road"][i], info["road"])
    rng = np.random.default_rng(9)
    done = [False] * num_envs
    n_resets = 0
    for _ in range(45):  # two autoresets (episodes of 20 steps)
        if control == "passive":
            acts = np.zeros(num_envs, dtype=np.int64)
        else:
            acts = rng.uniform(-1.2, 1.2, vec.action_space.shape).astype(np.float32)
        vo, vr, vterm, vtrunc, vinfo = vec.step(acts)
        for i, env in enumerate(singles):
            if done[i]:
                o, info = env.reset()
                r, term, trunc = 0.0, False, False
                n_resets += 1
                assert not vinfo["_reward_terms"][i]
            else:
                o, r, term, trunc, info = env.step(acts[i] if control != "passive" else 0)
                assert vinfo["_reward_terms"][i]
                for name, value in info["reward_terms"].items():
                    assert vinfo["reward_terms"][name][i] == pytest.approx(value, rel=1e-6, abs=1e-12)
            done[i] = term or trunc
            np.testing.assert_allclose(vo[i], o, rtol=1e-5, atol=1e-6)
            assert vr[i] == pytest.approx(r, rel=1e-6, abs=1e-12)
            assert vterm[i] == term and vtrunc[i] == trunc
            np.testing.assert_array_equal(vinfo["road"][i], info["road"])
            np.testing.assert_allclose(vinfo["state"][i], info["state"], rtol=1e-7, atol=1e-12)
            assert (
                vinfo["time"][i] == pytest.approx(info["time"])
                and vinfo["road_class"][i] == info["road_class"]
            )
    assert n_resets == 2 * num_envs


def test_vector_reset_mask_int_seed_and_errors():
    vec = gym.make_vec("road_env/QuarterCar-v0", num_envs=3, duration_s=0.1)
    obs, _ = vec.reset(seed=5)
    single = gym.make("road_env/QuarterCar-v0", duration_s=0.1)
    np.testing.assert_allclose(obs[2], single.reset(seed=7)[0], atol=1e-9)  # int seed → seed + i
    for _ in range(3):
        vec.step(np.zeros(3, np.int64))
    before = vec.unwrapped._X.copy()
    _, info = vec.reset(options={"reset_mask": np.array([False, True, False])})
    assert list(info["_road"]) == [False, True, False]
    np.testing.assert_array_equal(vec.unwrapped._X[[0, 2]], before[[0, 2]])
    vec.step(np.zeros(3, np.int64))  # sub-environments now at different steps
    with pytest.raises(ValueError, match="shape \\(3,\\)"):
        vec.step(np.zeros(2, np.int64))
    with pytest.raises(ValueError, match="3 seeds"):
        vec.reset(seed=[1, 2])
    # a list of NumPy integers, as the single env takes them; a bad one is named
    np.testing.assert_array_equal(
        vec.reset(seed=[np.int64(4), np.int64(5), np.int64(6)])[0], vec.reset(seed=[4, 5, 6])[0]
    )
    with pytest.raises(ValueError, match="integer >= 0, got -2"):
        vec.reset(seed=[1, -2, 3])
    semi = gym.make_vec("road_env/FullCar-v0", num_envs=2, control="semi_active")
    semi.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 4\)"):
        semi.step(np.zeros((2, 3), np.float32))
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("road_env/FullCar-v0", num_envs=0)


# -------------------------------------------------------------------------------- physics
@pytest.mark.parametrize(("env_cls", "model", "extra"), [
    (FullCarEnv, "full", "tire_force_RR"),
    (HalfCarEnv, "half", "wheel_acc_F"),
    (QuarterCarEnv, "quarter", "susp_defl"),
])  # fmt: skip
@pytest.mark.parametrize("noise", [0.0, 0.05])
def test_env_observations_equal_batch_simulation(env_cls, model, extra, noise):
    """One physics, two front doors: same seed → same road, same noise, same signals (to float32 rounding)."""
    sensors = ("heave_acc", "speed", extra)
    env = env_cls(sensor_noise=noise, sensors=sensors, road_class="C", speed_kmh=70.0, duration_s=5.0)
    obs, info = env.reset(seed=5)
    O, Q = [obs], [info["road"]]
    for _ in range(env.plant.n_steps):
        obs, _, _, _, info = env.step(0)
        O.append(obs)
        Q.append(info["road"])
    res = simulate(model, seed=5, channels=sensors, sensor_noise=noise, road_class="C", speed_kmh=70.0,
                   duration_s=5.0)  # fmt: skip
    np.testing.assert_array_equal(np.array(Q)[:-1], res.road[0])
    np.testing.assert_array_equal(env.episode.noise_std, res.noise_std[0])
    ref = res.channels[0]
    scale = np.abs(ref).max(axis=0)  # float32 observations: compare relative to each channel's peak
    np.testing.assert_allclose(np.array(O)[:-1] / scale, ref / scale, rtol=0, atol=2e-7)


def _solve_ivp_reference(env, x0, actions):
    """The continuous car with the commanded damping held over each step, integrated by solve_ivp."""
    p = env.plant
    q, dt, ss = env.episode.q, p.dt, p.ss
    x = x0
    out = [x]
    for k, a in enumerate(actions):
        dc = p.damping(np.clip(np.asarray(a, float), -1, 1)) - p.c_passive
        slope = (q[k + 1] - q[k]) / dt

        def rhs(t, x, k=k, slope=slope, dc=dc):
            return ss.derivative(x, q[k] + slope * t, slope, -dc * (p.Dv @ x))

        x = solve_ivp(rhs, (0.0, dt), x, method="DOP853", rtol=1e-9, atol=1e-14).y[:, -1]
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("env_cls", [FullCarEnv, HalfCarEnv, QuarterCarEnv])
@pytest.mark.parametrize("pattern", ["random", "softest"])
def test_semi_active_scheme_against_solve_ivp(env_cls, pattern, record_property):
    """Random damping commands every step (a typical exploring agent) and the softest dampers throughout (the
    least damped, hardest case): max state error relative to each state's peak; class B, 60 km/h, 0.01 s
    steps."""
    env = env_cls(control="semi_active", duration_s=2.0)
    _, info = env.reset(seed=3)
    n_c = env.plant.n_c
    rng = np.random.default_rng(1)
    acts = rng.uniform(-1, 1, (200, n_c)) if pattern == "random" else -np.ones((200, n_c))
    X = [info["state"]]
    for a in acts.astype(np.float32):
        X.append(env.step(a)[4]["state"])
    X = np.array(X)
    ref = _solve_ivp_reference(env, X[0], acts.astype(np.float32))
    err = np.abs(X - ref).max(axis=0) / np.abs(ref).max(axis=0)
    n = env.plant.model.n_dof
    record_property("max_rel_error_displacement", float(err[:n].max()))
    record_property("max_rel_error_velocity", float(err[n:].max()))
    limit = (0.003, 0.01) if pattern == "random" else (0.01, 0.03)
    assert err[:n].max() < limit[0] and err[n:].max() < limit[1]


def test_one_million_passive_steps_stay_finite():
    vec = gym.make_vec(
        "road_env/FullCar-v0", num_envs=1024, road_class="D", speed_kmh=(30, 120), duration_s=2.5
    )
    vec.reset(seed=0)
    a = np.zeros(1024, np.int64)
    worst = 0.0
    for _ in range(1000):  # 1024 × 1000 ≈ 1 M steps, four autoresets of every car
        obs, r, *_, info = vec.step(a)
        worst = max(worst, float(np.abs(obs).max()))
        assert np.isfinite(r).all()
    assert np.isfinite(info["state"]).all() and 0 < worst < 500


def test_sb3_ppo_short_run():
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny networks: extra threads only contend with the environment
    try:
        venv = make_vec_env("road_env/FullCar-v0", n_envs=2, seed=0, env_kwargs={"control": "semi_active"})
        model = PPO("MlpPolicy", venv, n_steps=256, batch_size=128, n_epochs=1, seed=0, device="cpu")
        model.learn(total_timesteps=2048)
        action, _ = model.predict(venv.reset(), deterministic=True)
    finally:
        torch.set_num_threads(threads)
    assert action.shape == (2, 4) and np.all(np.abs(action) <= 1)


# -------------------------------------------------------------------------------- rendering
@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_frames_and_double_close(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(30):
        env.step(env.action_space.sample())
    frame = env.render()
    assert (
        frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.shape[:2] == (400, 600)
    )
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5  # sky, road, car, wheels, springs …
    assert env.metadata["render_fps"] == 100
    env.close()
    env.close()


def test_render_modes_and_vector_frames():
    with pytest.warns(UserWarning, match="without specifying any render mode"):
        env = FullCarEnv()
        env.reset(seed=0)
        assert env.render() is None
    if not HAS_PYGAME:
        with pytest.raises(DependencyNotInstalled, match=r"pip install road-env\[render\]"):
            FullCarEnv(render_mode="human")
    vec = gym.make_vec("road_env/HalfCar-v0", num_envs=2, render_mode="rgb_array")
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (400, 600, 3) and f.dtype == np.uint8 for f in frames)
    vec.close()
    vec.close()


# -------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"colour": "red"}, r"unknown environment keyword\(s\) \['colour'\]; valid keywords: \['model', 'road_c"),
    ({"road_class": "Z"}, r"unknown ISO 8608 road class 'Z'; valid classes: 'A', 'B'"),
    ({"road_class": "b"}, "did you mean 'B'"),
    ({"road_class": ()}, "non-empty tuple of classes"),
    ({"sensors": ("heave_acc", "yaw")}, r"unknown sensor channel\(s\) \['yaw'\].*valid channels: \['speed'"),
    ({"sensors": ()}, "at least one channel"),
    ({"sensors": ("heave_acc", "heave_acc")}, "must not repeat"),
    ({"control": "magic"}, r"unknown control mode 'magic'; valid modes: \('passive', 'semi_active', 'act"),
    ({"dt": 0.0}, r"dt must be in \[0.0001, 0.1\] s, got 0.0"),
    ({"dt": -0.01}, r"dt must be in \[0.0001, 0.1\] s"),
    ({"duration_s": 0}, r"duration_s must be in \(0, 3600\] s, got 0"),
    ({"duration_s": 0.001}, "shorter than one step"),
    ({"speed_kmh": 0.0}, r"speed_kmh must be in \[1, 250\] km/h"),
    ({"speed_kmh": -30}, r"speed_kmh must be in \[1, 250\] km/h"),
    ({"speed_kmh": (90, 40)}, r"speed_kmh range is inverted: low = 90.0 > high = 40.0"),
    ({"speed_kmh": (40, 60, 80)}, r"must be \(low, high\)"),
    ({"speed_kmh": 400}, r"in \[1, 250\] km/h"),
    ({"speed_kmh": "fast"}, "must be a speed or a"),
    ({"sensor_noise": -0.1}, r"sensor_noise must be in \[0, 1\] fraction of channel RMS, got -0.1"),
    ({"vehicle": HalfCarParams()}, "vehicle for the full car must be FullCarParams"),
    ({"vehicle": {"mass": 1}}, r"unknown FullCarParams key\(s\) \['mass'\]"),
    ({"reward_weights": {"ride": 1.0}}, r"unknown reward term\(s\) \['ride'\].*valid terms: \['heave_acc'"),
    ({"render_mode": "ascii"}, "unknown render_mode 'ascii'"),
    ({"model": "half"}, "FullCarEnv is the full car"),
])  # fmt: skip
def test_bad_settings_raise_naming_value_and_choices(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FullCarEnv(**kwargs)


def test_bad_input_through_make_and_family():
    with pytest.raises(ValueError, match="unknown model 'bus'; valid models"):
        gym.make("road_env/QuarterToFullCar-v0", model="bus")
    with pytest.raises(ValueError, match="unknown environment keyword"):
        gym.make("road_env/HalfCar-v0", wheels=3)
    with pytest.raises(ValueError, match="valid channels"):
        gym.make_vec("road_env/QuarterCar-v0", num_envs=2, sensors=("pitch_acc",))
    env = HalfCarEnv(control="semi_active")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(2,\).*got shape \(4,\)"):
        env.step(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0.0], np.float32))
    with pytest.raises(ValueError, match=r"action must be finite \(NaN and ±inf are refused\)"):
        env.step(np.array([np.inf, 0.0], np.float32))
    _, _, _, _, info = env.step(np.array([1e300, -5.0]))  # finite but out of range: they act as the bounds
    ref = HalfCarEnv(control="semi_active")
    ref.reset(seed=0)
    # the refused steps did not advance the env: its first step equals a fresh env's step at the bounds
    np.testing.assert_array_equal(info["state"], ref.step(np.array([1.0, -1.0]))[4]["state"])
    vec = gym.make_vec("road_env/HalfCar-v0", num_envs=2, control="semi_active")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"must be finite .* got -inf at sub-environment 1, corner R"):
        vec.step(np.array([[0.0, 0.0], [0.0, -np.inf]]))


def test_vehicle_parameters_are_used():
    heavy = FullCarParams(m=1200.0)
    assert FullCarEnv(vehicle=heavy).plant.model.M[4, 4] == 1200.0
    assert HalfCarEnv(vehicle=heavy).plant.model.M[2, 2] == 1200.0
    assert QuarterCarEnv(vehicle=QuarterCarParams(m_s=300.0)).plant.model.M[1, 1] == 300.0
    assert QuarterCarEnv(vehicle={"m_u": 40.0}).plant.model.M[0, 0] == 40.0
    assert "heave_acc" in valid_sensors("quarter") and "speed" in valid_sensors("full")
