"""The clipped-optimal LQR oracle: a stabilising Riccati gain, the damper range, and better than passive."""

from __future__ import annotations

import numpy as np
import pytest

from agents.comfort import wk_state_space
from agents.rollout import run_episode
from agents.tasks.semi_active.controllers import C_MAX, C_MIN, make_controller
from agents.tasks.semi_active.env import make_task_env
from agents.tasks.semi_active.lqr import ClippedLQRController, lqr_gain


def test_gain_stabilises_the_active_car_and_vanishes_for_costly_force():
    from road_env.vehicle import build_model, state_space

    k = lqr_gain()
    ss = state_space(build_model("full"), ["heave_acc"])
    n = ss.A.shape[0]
    # closed loop of the car alone with the road held at 0 and the Wk filter fed by the heave acceleration
    aw, bw, _, _ = wk_state_space()
    nw = len(aw)
    a = np.block([[ss.A, np.zeros((n, nw))], [bw @ ss.C, aw]])
    b = np.vstack([ss.Bf, bw @ ss.Df])
    kx = np.hstack([k[:, :n], k[:, n + 4 :]])
    assert np.linalg.eigvals(a - b @ kx).real.max() < 0
    # an expensive force: the gain (force per state) falls towards 0, i.e. towards the passive car
    assert np.abs(lqr_gain({"force": 1e2})).max() < 1e-3 * np.abs(k).max()
    with pytest.raises(ValueError, match="unknown LQR weights"):
        lqr_gain({"heave": 1.0})


def test_lqr_oracle_in_range_and_beats_passive():
    env = make_task_env("none", road_class="C", speed_kmh=60.0, duration_s=4.0)
    lqr = ClippedLQRController()
    obs, info = env.reset(seed=21)
    lqr.reset()
    cs = []
    for _ in range(100):
        obs, *_, info = env.step(lqr.act(obs, info))
        cs.append(lqr.damping(info["state"], info["road"]))
    cs = np.array(cs)
    assert (cs >= C_MIN).all() and (cs <= C_MAX).all() and np.ptp(cs) > 1000  # it does switch
    with pytest.raises(ValueError, match="road"):
        lqr.damping(info["state"])
    m_lqr, m_pass = run_episode(lqr, env, 21), run_episode(make_controller("passive"), env, 21)
    assert m_lqr["wk_rms_heave"] < 0.8 * m_pass["wk_rms_heave"]
    assert m_lqr["rel_dyn_tire_load"] < 1.05 * m_pass["rel_dyn_tire_load"]


def test_relative_coordinates_are_the_same_law_and_groups_can_be_withheld():
    from agents.tasks.semi_active.lqr import FEEDBACK_GROUPS

    rng = np.random.default_rng(3)
    k_abs = lqr_gain()
    ctrl = ClippedLQRController()
    for _ in range(5):
        x, q, xw = rng.normal(size=14) * 0.01, rng.normal(size=4) * 0.01, rng.normal(size=6)
        ctrl._xw = xw
        f_abs = -k_abs @ np.concatenate([x, q, xw])
        v_rel = ctrl.velocities(x)[2]
        c_abs = np.clip(ctrl.c_passive - f_abs / v_rel, C_MIN, C_MAX)
        np.testing.assert_allclose(ctrl.damping(x, q), c_abs, rtol=1e-9)
    no_tire = ClippedLQRController(drop=("tire_defl",))
    assert np.all(no_tire.K[:, FEEDBACK_GROUPS["tire_defl"]] == 0)
    np.testing.assert_array_equal(no_tire.K[:, 4:], ctrl.K[:, 4:])
    with pytest.raises(ValueError, match="unknown feedback groups"):
        ClippedLQRController(drop=("wheel",))
