"""The active plant with a first-order actuator lag (``actuator_lag_s``) against an independent integration
(``scipy.integrate.solve_ivp`` on the car's ODE plus ``τ ḟ = u − f``), the vector environment against the single
one, and the bad-input messages."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from road_env.envs import FullCarEnv, HalfCarEnv, QuarterCarEnv


def _reference(env, x0, actions, tau):
    """[z; ż; f] by solve_ivp: the car's own derivative with the acting force f, and the lag written out."""
    p = env.plant
    q, dt, ss, nx = env.episode.q, p.dt, p.ss_car, p.ss_car.n_states
    x = x0
    out = [x]
    for k, a in enumerate(actions):
        u = p.max_force * np.clip(np.asarray(a, float), -1, 1)
        slope = (q[k + 1] - q[k]) / dt

        def rhs(t, s, k=k, slope=slope, u=u):
            f = s[nx:]
            return np.concatenate([ss.derivative(s[:nx], q[k] + slope * t, slope, f), (u - f) / tau])

        x = solve_ivp(rhs, (0.0, dt), x, method="DOP853", rtol=1e-10, atol=1e-14).y[:, -1]
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("env_cls", [FullCarEnv, HalfCarEnv, QuarterCarEnv])
def test_lagged_active_plant_matches_solve_ivp(env_cls):
    tau = 0.025
    env = env_cls(control="active", actuator_lag_s=tau, duration_s=1.0, sensors=None)
    _, info = env.reset(seed=4)
    n_c, nx = env.plant.n_c, env.plant.ss_car.n_states
    assert info["state"].shape == (nx + n_c,) and not info["state"][nx:].any()  # forces start at 0
    acts = np.random.default_rng(2).uniform(-1.2, 1.2, (60, n_c)).astype(np.float32)
    X, Y = [info["state"]], []
    for a in acts:
        obs, *_, info = env.step(a)
        X.append(info["state"])
        Y.append(obs)
    X = np.array(X)
    ref = _reference(env, X[0], acts, tau)
    scale = np.abs(ref).max(axis=0)
    np.testing.assert_allclose(X / scale, ref / scale, rtol=0, atol=1e-7)
    # the acting force lags the command: after one step of 0.01 s it reached 1 − e^(−dt/τ) of it
    u0 = env.plant.max_force * np.clip(acts[0], -1, 1)
    np.testing.assert_allclose(X[1][nx:], u0 * (1 - np.exp(-0.01 / tau)), rtol=1e-9)
    # observations: the car's output map with the acting force (not the command)
    p, q = env.plant, env.episode.q
    k = 30
    y = p.ss_car.C @ ref[k + 1][:nx] + p.ss_car.Dq @ q[k + 1] + p.ss_car.Dqd @ ((q[k + 1] - q[k]) / p.dt)
    y = y + p.ss_car.Df @ ref[k + 1][nx:]
    n_obs = p.n_obs
    np.testing.assert_allclose(Y[k], y[:n_obs].astype(np.float32), rtol=1e-5, atol=1e-6)


def test_zero_lag_is_the_unlagged_plant():
    a = np.random.default_rng(0).uniform(-1, 1, (20, 4)).astype(np.float32)
    envs = [FullCarEnv(control="active", duration_s=0.5), FullCarEnv(control="active", actuator_lag_s=0.0,
                                                                   duration_s=0.5)]  # fmt: skip
    outs = []
    for env in envs:
        env.reset(seed=1)
        outs.append([env.step(x)[0] for x in a])
    np.testing.assert_array_equal(outs[0], outs[1])


def test_vector_env_equals_single_env_with_lag():
    kw = dict(control="active", actuator_lag_s=0.03, duration_s=0.3, road_class="C", speed_kmh=80.0)
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=3, vectorization_mode="vector_entry_point", **kw)
    obs_v, info_v = vec.reset(seed=10)
    singles = [gym.make("road_env/FullCar-v0", **kw).unwrapped for _ in range(3)]
    obs_s = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_allclose(obs_v, np.array(obs_s), rtol=1e-6, atol=1e-7)
    rng = np.random.default_rng(5)
    for _ in range(25):  # the episode ends after 30 steps: no autoreset in between
        a = rng.uniform(-1, 1, (3, 4)).astype(np.float32)
        obs_v, _r_v, *_, info_v = vec.step(a)
        steps = [e.step(a[i]) for i, e in enumerate(singles)]
        np.testing.assert_allclose(obs_v, np.array([s[0] for s in steps]), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(info_v["state"], np.array([s[4]["state"] for s in steps]), rtol=1e-9,
                                   atol=1e-9)  # fmt: skip


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(control="semi_active", actuator_lag_s=0.02), "needs control='active'"),
        (dict(control="active", actuator_lag_s=-0.01), r"actuator_lag_s must be in \[0, 1\] s"),
        (dict(control="active", actuator_lag_s=0.02, vehicle="nonlinear"), "linear car only"),
    ],
)
def test_bad_actuator_lag(kw, match):
    with pytest.raises(ValueError, match=match):
        FullCarEnv(**kw)
