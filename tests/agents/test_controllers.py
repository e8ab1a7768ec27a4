"""Classical controllers, the Wk weighting and the task env."""

from __future__ import annotations

import numpy as np
import pytest

from agents.comfort import WK_TABLE, wk_analog_gain, wk_gain, wk_rms
from agents.controllers import C_MAX, C_MIN, damping_to_action, make_controller
from agents.evaluate import run_episode
from agents.task import SENSORS, make_task_env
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
    assert env.observation_space.shape == (len(SENSORS),)
    m_p = run_episode(make_controller("passive"), env, 0)
    m_s = run_episode(make_controller("skyhook"), env, 0)
    for m in (m_p, m_s):
        assert set(m) >= {"wk_rms_heave", "rms_pitch_acc", "rel_dyn_tire_load", "rms_travel_m", "travel_hits"}
        assert all(np.isfinite(v) for v in m.values())
    assert m_s["wk_rms_heave"] < m_p["wk_rms_heave"]
    for road in ("estimated", "true"):
        e = make_task_env(road, duration_s=1.0)
        obs, _ = e.reset(seed=0)
        assert obs.shape == (len(SENSORS) + 10,) and e.observation_space.contains(obs)
