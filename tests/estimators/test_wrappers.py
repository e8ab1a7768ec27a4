"""Road observation wrappers: checkers, composition, reset semantics, vector ≡ single, oracle layout."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import road_env  # noqa: F401
from estimators import KalmanRoadEstimator
from estimators.streaming import (
    RoadEstimateObservation,
    RoadEstimateVectorObservation,
    TrueRoadObservation,
    TrueRoadVectorObservation,
)

ENV_ID = "road_env/FullCar-v0"
SENSORS = ("heave_acc", "roll_acc", "pitch_acc", "susp_vel_LF", "susp_vel_RF", "susp_vel_LR", "susp_vel_RR")
KW = {"control": "semi_active", "sensors": SENSORS, "road_class": "C", "speed_kmh": (40.0, 80.0)}


def _kalman():
    return KalmanRoadEstimator(("heave_acc", "pitch_acc"), road_class="C", speed_kmh=60.0).fit()


def _make(kind: str, **kw):
    env = gym.make(ENV_ID, **{**KW, **kw})
    if kind == "estimate":
        return RoadEstimateObservation(env, preview_s="wheelbase", n_preview=6)
    if kind == "kalman":
        return RoadEstimateObservation(env, _kalman(), preview_s=0.1, n_preview=4)
    return TrueRoadObservation(env, preview_s="wheelbase", n_preview=6)


@pytest.mark.parametrize("kind", ["estimate", "kalman", "true"])
def test_checkers(kind):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = _make(kind, duration_s=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # the one warning every wrapped env gets from gymnasium's checker (it is not about this wrapper)
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)
    assert env.observation_space.shape == (len(SENSORS) + 2 + (4 if kind == "kalman" else 6),)


def test_layout_and_spec():
    env = _make("true", duration_s=1.0)
    obs, info = env.reset(seed=3)
    n = len(SENSORS)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert obs[n] == pytest.approx(info["road"][0], abs=1e-7)
    assert obs[n + 1] == 0.0
    np.testing.assert_allclose(obs[n + 2 :], info["road"][0], atol=1e-7)  # history holds the first value
    roads = [info["road"][0]]
    for _ in range(40):
        obs, *_, info = env.step(env.action_space.sample())
        roads.append(info["road"][0])
    assert obs[n] == pytest.approx(roads[-1], abs=1e-7)
    # oldest preview point: wheelbase / speed seconds back, interpolated
    back = env.unwrapped.plant.model.wheelbase / (info["speed"] * 0.01)
    k = len(roads) - 1 - back
    want = np.interp(k, np.arange(len(roads)), roads)
    assert obs[n + 2] == pytest.approx(want, abs=1e-6)
    assert env.spec is not None and env.spec.kwargs is not None
    assert isinstance(env, gym.utils.RecordConstructorArgs)
    assert env._saved_kwargs["preview_s"] == "wheelbase"


def test_true_road_lag():
    env = TrueRoadObservation(gym.make(ENV_ID, **KW), lag_s=0.05)
    _, info = env.reset(seed=0)
    roads = [info["road"][0]]
    for _ in range(10):
        obs, *_, info = env.step(env.action_space.sample())
        roads.append(info["road"][0])
    assert obs[len(SENSORS)] == pytest.approx(roads[-6], abs=1e-7)
    assert obs[len(SENSORS) + 1] == pytest.approx(0.05)


def test_composes_with_gymnasium_wrappers():
    env = _make("kalman", duration_s=0.5)
    env = gym.wrappers.FrameStackObservation(gym.wrappers.NormalizeObservation(env), 3)
    env = gym.wrappers.RecordEpisodeStatistics(env)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3, len(SENSORS) + 6)
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(env.action_space.sample())
        done = term or trunc
    assert "episode" in info
    pickle.loads(pickle.dumps(_make("kalman", duration_s=0.5)))


@pytest.mark.parametrize("kind", ["estimate", "kalman"])
def test_reset_clears_estimator_state(kind):
    env = _make(kind, duration_s=2.0)
    a = np.full(4, 0.3, np.float32)

    def episode(seed):
        out = [env.reset(seed=seed)[0]]
        for _ in range(150):
            out.append(env.step(a)[0])
        return np.array(out)

    first = episode(7)
    episode(8)  # a different episode in between leaves state behind unless reset clears it
    np.testing.assert_array_equal(episode(7), first)
    # the estimate is not trivially zero
    assert np.abs(first[:, len(SENSORS)]).max() > 1e-4


@pytest.mark.parametrize("kind", ["estimate", "kalman", "true"])
def test_vector_matches_single_across_autoreset(kind):
    # 1.5 s episodes: the shipped FIR's block-tied taps (older than ~1 s) and its look-aheads (every 1 s, on
    # one clock for all sub-environments) take part, before and after the autoresets
    n, dur = 3, 1.5
    T = round(dur / 0.01)
    kw = {**KW, "duration_s": dur}
    est = _kalman() if kind == "kalman" else None
    venv = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    if kind == "true":
        venv = TrueRoadVectorObservation(venv, preview_s="wheelbase", n_preview=6)

        def mk():
            return TrueRoadObservation(gym.make(ENV_ID, **kw), preview_s="wheelbase", n_preview=6)

    else:
        if est is None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                est = RoadEstimateObservation(gym.make(ENV_ID, **kw)).estimator
        prev = (0.1, 4) if kind == "kalman" else ("wheelbase", 6)
        venv = RoadEstimateVectorObservation(venv, est, preview_s=prev[0], n_preview=prev[1])

        def mk():
            return RoadEstimateObservation(gym.make(ENV_ID, **kw), est, preview_s=prev[0], n_preview=prev[1])

    acts = np.linspace(-0.8, 0.8, n * 4).reshape(n, 4).astype(np.float32)
    vobs = [venv.reset(seed=100)[0]]
    for _ in range(2 * T + 5):  # two autoresets
        vobs.append(venv.step(acts)[0])
    vobs = np.array(vobs)
    assert vobs.shape[2] == venv.single_observation_space.shape[0]
    for i in range(n):
        env = mk()
        seq = [env.reset(seed=100 + i)[0]]
        while len(seq) < len(vobs):
            for _ in range(T):
                seq.append(env.step(acts[i])[0])
            seq.append(env.reset()[0])
        seq = np.array(seq[: len(vobs)])
        np.testing.assert_allclose(vobs[:, i], seq, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("kind", ["kalman", "estimate"])
def test_vector_partial_reset_mask(kind):
    # the shipped FIR (kind "estimate") resets one sub-environment off its shared clock (step_reset); 130 steps
    # before and after: its block-tied taps and look-aheads take part on both sides
    kw = {**KW, "duration_s": 3.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = _kalman() if kind == "kalman" else RoadEstimateObservation(gym.make(ENV_ID, **kw)).estimator
    venv = RoadEstimateVectorObservation(
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **kw), est, preview_s=0.05
    )
    venv.reset(seed=0)
    a = np.zeros((2, 4), np.float32)
    a[:, 0] = 0.5
    before = [venv.step(a)[0] for _ in range(130)]
    obs, _ = venv.reset(seed=[None, 5], options={"reset_mask": np.array([False, True])})
    np.testing.assert_array_equal(obs[0], before[-1][0])  # the other sub-environment did not step
    single = RoadEstimateObservation(gym.make(ENV_ID, **kw), est, preview_s=0.05)
    s0, _ = single.reset(seed=5)
    np.testing.assert_allclose(obs[1], s0, rtol=1e-6, atol=1e-7)
    # and env 0 goes on as if nothing happened: compare with a run without the partial reset
    ref = RoadEstimateVectorObservation(
        gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **kw), est, preview_s=0.05
    )
    ref.reset(seed=0)
    for _ in range(130):
        ref.step(a)
    for _ in range(130):
        o1 = venv.step(a)[0]
        np.testing.assert_allclose(o1[1], single.step(a[1])[0], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(o1[0], ref.step(a)[0][0], rtol=1e-5, atol=1e-6)


def test_bad_sensors_raise():
    env = gym.make(ENV_ID, control="semi_active", sensors=("susp_vel_LF",))
    with pytest.raises(ValueError, match="heave_acc"):
        RoadEstimateObservation(env, _kalman())


def test_default_estimator_fallback_warns():
    env = gym.make(ENV_ID, control="semi_active", sensors=("heave_acc", "susp_vel_LF"), duration_s=0.2)
    with pytest.warns(UserWarning, match="KalmanRoadEstimator"):
        w = RoadEstimateObservation(env)
    obs, _ = w.reset(seed=0)
    assert obs.shape == (4,) and np.isfinite(obs).all()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        shipped = RoadEstimateObservation(gym.make(ENV_ID, **KW)).estimator
    from estimators.defaults import select_default

    # the shipped kind the measurement picks for these sensors (selection.json), not a fallback
    assert type(shipped) is type(select_default(SENSORS, lag="shortest"))
    assert type(shipped).__name__ in ("WienerEstimator", "NeuralResidualEstimator", "WienerBankEstimator")
