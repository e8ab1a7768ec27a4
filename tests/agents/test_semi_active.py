"""Classical controllers, the Wk weighting and the task env."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from agents.comfort import WK_TABLE, wk_analog_gain, wk_filter, wk_gain, wk_rms
from agents.observation import SENSORS
from agents.rollout import run_episode
from agents.tasks.semi_active.controllers import C_MAX, C_MIN, damping_to_action, make_controller
from agents.tasks.semi_active.env import make_task_env
from road_env.envs.config import SEMI_ACTIVE_DAMPING


@pytest.mark.parametrize("name", ["passive", "skyhook", "groundhook", "hybrid"])
def test_controllers_respect_damper_range(name):
    rng = np.random.default_rng(0)
    ctrl = make_controller(name)
    states = rng.normal(size=(5000, 14)) * np.r_[np.full(7, 0.01), np.full(7, 0.3)]
    states[:100, 7:] = 0.0  # zero relative velocity
    states[100:200, 7:11] = states[100:200, 11:12]  # wheels moving with the body centre
    c = ctrl.damping(states)
    assert c.shape == (5000, 4) and np.isfinite(c).all()
    assert (c >= C_MIN).all() and (c <= C_MAX).all()
    a = ctrl.act(None, {"state": states[0]})
    assert a.shape == (4,) and a.dtype == np.float32 and (np.abs(a) <= 1).all()
    assert (C_MIN, C_MAX) == SEMI_ACTIVE_DAMPING


def test_action_mapping_and_passive():
    np.testing.assert_allclose(damping_to_action(np.array([500.0, 6000.0, 3250.0, 1e5])), [-1, 1, 0, 1])
    c = make_controller("passive").damping(np.zeros(14))
    np.testing.assert_allclose(c, [2845, 2845, 3340, 3340])


def test_skyhook_logic():
    sky = make_controller("skyhook", c_sky=2000.0)
    state = np.zeros(14)
    state[11] = 0.1  # heave velocity up: every body corner moves up at 0.1 m/s
    state[7:11] = [0.05, 0.15, -0.1, 0.1]  # wheels: v_rel = 0.05, -0.05, 0.2, 0.0
    c = sky.damping(state)
    assert c[0] == pytest.approx(np.clip(2000 * 0.1 / 0.05, C_MIN, C_MAX))
    assert c[1] == C_MIN  # v_b · v_rel < 0
    assert c[2] == pytest.approx(1000.0)
    assert c[3] == C_MIN


def test_wk_against_iso_table():
    f = np.array(list(WK_TABLE))
    want = np.array(list(WK_TABLE.values()))
    np.testing.assert_allclose(wk_analog_gain(f), want, rtol=0.01)
    np.testing.assert_allclose(wk_gain(f[f <= 10], 100.0), want[f <= 10], rtol=0.01)  # the env's 100 Hz
    np.testing.assert_allclose(wk_gain(f, 1000.0), want, rtol=0.01)
    assert wk_gain(np.array([1.0]), 100.0)[0] == pytest.approx(0.482, abs=0.005)
    # a 6 Hz sine of amplitude 1: RMS 1/√2 times ~1.05
    t = np.arange(0, 20, 0.01)
    assert wk_rms(np.sin(2 * np.pi * 6 * t), 0.01, 5.0) == pytest.approx(1.05 / np.sqrt(2), rel=0.02)


def test_task_env_and_episode_metrics():
    env = make_task_env("none", road_class="B", speed_kmh=60.0, duration_s=2.0)
    assert env.observation_space.shape == (len(SENSORS) + N_WK,)
    assert make_task_env("none", reward="env").observation_space.shape == (len(SENSORS),)
    m_p = run_episode(make_controller("passive"), env, 0)
    m_s = run_episode(make_controller("skyhook"), env, 0)
    for m in (m_p, m_s):
        assert set(m) >= {"wk_rms_heave", "rms_pitch_acc", "rel_dyn_tire_load", "rms_travel_m", "travel_hits"}
        assert all(np.isfinite(v) for v in m.values())
    assert m_s["wk_rms_heave"] < m_p["wk_rms_heave"]
    for road in ("estimated", "true"):
        e = make_task_env(road, duration_s=1.0)
        obs, _ = e.reset(seed=0)
        assert obs.shape == (len(SENSORS) + 10 + N_WK,) and e.observation_space.contains(obs)
    with pytest.raises(ValueError, match="reward must be one of"):
        make_task_env("none", reward="comfort")


N_WK = 6  # states of the 100 Hz digital Wk filter appended by the Wk reward


def test_wk_reward_matches_offline_filter_and_env_cost():
    """Online Wk (state space) against scipy's sosfilt on the whole record, and the reward against the env's
    own cost on the same episode: they differ exactly by the heave term, w_heave·(a² − w²)."""
    kw = {"road_class": "C", "speed_kmh": 50.0, "duration_s": 3.0}
    env_wk, env_raw = make_task_env("none", **kw), make_task_env("none", reward="env", **kw)
    rng = np.random.default_rng(4)
    o1, _ = env_wk.reset(seed=9)
    o2, _ = env_raw.reset(seed=9)
    heave, w_online, r_wk, r_raw = [], [], [], []
    done = False
    while not done:
        a = rng.uniform(-1, 1, 4).astype(np.float32)
        o1, r1, term, trunc, info = env_wk.step(a)
        o2, r2, *_ = env_raw.step(a)
        heave.append(o1[0])
        w_online.append(info["wk_heave_acc"])
        r_wk.append(r1)
        r_raw.append(r2)
        done = term or trunc
    np.testing.assert_array_equal(o1[: len(SENSORS)], o2)
    heave, w_online = np.array(heave, dtype=np.float64), np.array(w_online)
    w_offline = scipy.signal.sosfilt(wk_filter(100.0), heave)
    np.testing.assert_allclose(w_online, w_offline, rtol=1e-6, atol=1e-9 * np.abs(w_offline).max())
    w_heave = env_wk.unwrapped.config.weights["heave_acc"]
    np.testing.assert_allclose(
        np.array(r_raw) - np.array(r_wk), w_heave * (w_online**2 - heave**2), atol=1e-5
    )
    assert np.abs(o1[len(SENSORS) :]).max() < 20  # normalised filter state


def test_residual_force_action():
    """Zero correction reproduces the controller; a force command is realised exactly where the damper can
    produce it (c within range), else the damper saturates at the nearer end."""
    from agents.tasks.semi_active.env import FORCE_SCALE_N, ResidualAction

    kw = {"road_class": "C", "speed_kmh": 60.0, "duration_s": 1.0}
    sky = make_controller("skyhook")
    env = make_task_env("none", residual="skyhook", action="force", **kw)
    _, info = env.reset(seed=2)
    command = env.get_wrapper_attr("command")  # ResidualAction.command, through the other wrappers
    D = make_controller("passive").D
    rng = np.random.default_rng(0)
    for _ in range(50):
        state = info["state"]
        np.testing.assert_allclose(command(np.zeros(4)), sky.act(None, info), atol=1e-6)
        a = rng.uniform(-1, 1, 4)
        c = (command(a).astype(np.float64) + 1) / 2 * (C_MAX - C_MIN) + C_MIN
        v_rel = D @ state[7:]
        v_rel = np.where(np.abs(v_rel) < 1e-9, 1e-9, v_rel)  # at rest (the first step) no damping gives force
        want = -(-sky.damping(state) * v_rel + FORCE_SCALE_N * a) / v_rel  # damping that gives the force
        inside = (want > C_MIN + 1) & (want < C_MAX - 1)
        np.testing.assert_allclose(c[inside], want[inside], rtol=1e-4)
        np.testing.assert_allclose(c[~inside], np.clip(want[~inside], C_MIN, C_MAX), rtol=1e-4)
        *_, info = env.step(a.astype(np.float32))
    with pytest.raises(ValueError, match="action must be one of"):
        make_task_env("none", action="torque")
    with pytest.raises(ValueError, match="needs a controller"):
        ResidualAction(make_task_env("none", reward="env"), None, "damping")


def test_residual_scale_bounds_the_correction():

    env = make_task_env("none", residual="skyhook", residual_scale=0.25, duration_s=0.5)
    _, info = env.reset(seed=1)
    command = env.get_wrapper_attr("command")
    a = np.array([1.0, -1.0, 0.5, 0.0])
    base = make_controller("skyhook").act(None, info)
    np.testing.assert_allclose(command(a), np.clip(base + 0.25 * a, -1, 1), atol=1e-6)
    with pytest.raises(ValueError, match="scale"):
        make_task_env("none", residual="skyhook", residual_scale=0.0)


def test_summary_gap_share_is_undefined_without_a_true_road_gain():
    from agents.tasks.semi_active.table import summarize

    def rows(n, e, t):
        base = {"road_class": "B", "speed_kmh": 60.0, "rel_dyn_tire_load": 0.1}
        wk = {
            "passive": 0.4,
            "skyhook": 0.24,
            "agent-no-road": n,
            "agent-estimated-road": e,
            "agent-true-road": t,
        }
        return [{**base, "controller": k, "wk_rms_heave": v} for k, v in wk.items()]

    s = summarize(rows(0.25, 0.23, 0.21))[0]
    assert s["estimated_gap_captured_%"] == pytest.approx(50.0)
    assert s["true_road_wk_gain_%"] == pytest.approx(16.0)
    assert s["agent-estimated-road_wk_vs_skyhook_%"] == pytest.approx(100 * (0.23 / 0.24 - 1))
    s = summarize(rows(0.24, 0.25, 0.25))[0]  # the true road makes it worse: no share to speak of
    assert np.isnan(s["estimated_gap_captured_%"]) and s["true_road_wk_gain_%"] < 0
