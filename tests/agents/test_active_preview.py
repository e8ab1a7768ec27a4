"""The active-preview task: the force compensation is exact superposition, the preview LQ is stable and beats the
same LQ without preview on a fixed seed, the LQG reads only sensors, and the quick table runs with the expected
ordering."""

import json
import subprocess
import sys

import numpy as np
import pytest

from agents.rollout import PassiveActor, active_metrics
from agents.tasks.active_preview.controllers import ActiveSkyhook
from agents.tasks.active_preview.env import ForceCompensation, make_active_env
from agents.tasks.active_preview.lq_preview import PreviewLQController, preview_lq_gain, rear_horizon_steps
from agents.tasks.active_preview.lqg import LQGController


def test_force_compensation_recovers_the_passive_sensors():
    env = make_active_env("none", duration_s=2.0)
    comp = ForceCompensation(make_active_env("none", duration_s=2.0).unwrapped)
    o_p, _ = env.reset(seed=4)
    o_c, _ = comp.reset(seed=4)
    np.testing.assert_allclose(o_c, o_p, rtol=0, atol=1e-6)
    rng = np.random.default_rng(0)
    for _ in range(150):
        o_p, *_ = env.step(np.zeros(4, np.float32))
        a = rng.uniform(-1, 1, 4).astype(np.float32)
        o_c, *_, info = comp.step(a)
        assert not np.allclose(info["raw_obs"], o_p)  # the forces do change what the sensors read
        scale = np.maximum(np.abs(o_p), 1e-3)
        np.testing.assert_allclose(o_c / scale, o_p / scale, rtol=0, atol=2e-5)


@pytest.mark.parametrize(("h_front", "h_rear"), [(0, 0), (0, 13), (10, 23)])
def test_preview_lq_closed_loop_is_stable(h_front, h_rear):
    plant = make_active_env("none", duration_s=1.0).unwrapped.plant
    K = preview_lq_gain(plant, h_front, h_rear)
    assert K.shape[0] == 4 and np.all(np.isfinite(K))
    # closed loop of the car part: x⁺ = (Ad − Bfd K_x) x with the road held at zero
    nx = plant.n_x
    eig = np.linalg.eigvals(plant.dss.Ad - plant.dss.Bfd @ K[:, :nx])
    assert np.abs(eig).max() < 1.0


def test_rear_horizon():
    assert rear_horizon_steps(2.199, 60 / 3.6, 0.01) == 13
    assert rear_horizon_steps(2.199, 60 / 3.6, 0.01, lag_s=0.13) == 0
    assert rear_horizon_steps(2.199, 30 / 3.6, 0.01, lag_s=0.07) == 19


def test_lq_preview_beats_lq_without_preview_on_a_fixed_seed():
    env = make_active_env("true", duration_s=10.0)
    now = active_metrics(PreviewLQController(env, preview="none"), env, 1000)
    prev = active_metrics(PreviewLQController(env, preview="buffer"), env, 1000)
    passive = active_metrics(PassiveActor(), env, 1000)
    assert prev["wk_rms_heave"] < 0.9 * now["wk_rms_heave"] < 0.9 * passive["wk_rms_heave"]
    assert prev["rms_pitch_acc"] < now["rms_pitch_acc"]


def test_lqg_reads_only_the_sensors():
    env = make_active_env("none", duration_s=6.0)
    ctrl = LQGController(env)
    obs, info = env.reset(seed=1000)
    ctrl.reset()
    blind = {"speed": info["speed"]}  # no state, no road
    for _ in range(50):
        obs, *_, info = env.step(ctrl.act(obs, blind))
    m_lqg = active_metrics(LQGController(env), env, 1000)
    m_sky = active_metrics(ActiveSkyhook(env, c_sky=300.0), env, 1000)
    m_pas = active_metrics(PassiveActor(), env, 1000)
    assert m_lqg["wk_rms_heave"] < 0.8 * min(m_pas["wk_rms_heave"], m_sky["wk_rms_heave"])


@pytest.mark.slow
def test_quick_table_cli(tmp_path):
    out = tmp_path / "t.json"
    r = subprocess.run(
        [sys.executable, "-m", "agents.cli", "evaluate-agents", "--task", "active-preview", "--quick", "--json",
         str(out)], capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    rows = {row["row"]: row for row in json.loads(out.read_text())["rows"]}
    wk = {k: v["wk_rms_heave"] for k, v in rows.items()}
    assert wk["true preview"] < wk["road now (LQ, true state)"] < wk["passive"]
    assert wk["estimated preview, lag 0 s"] < wk["road now (LQ, true state)"]
    assert rows["true preview"]["oracle_wk_rms_heave"] == wk["true preview"]
    assert wk["shuffled buffer"] > wk["estimated preview, lag 0 s"]


def test_short_active_training_saves_loads_predicts(active_policy):
    from agents.policy_io import load_policy
    from agents.tasks.active_preview.agent_env import make_agent_env

    out, rec = active_policy
    side = json.loads(out.with_suffix(".json").read_text())
    assert rec["timesteps"] >= 120 and side["task"] == "active-preview" and side["seed"] == 2
    assert side["reward_weights"]["susp_travel"] > 10  # the constrained multipliers, not the env's default 1
    env = make_agent_env("true", duration_s=0.5)
    obs = [env.reset(seed=3)[0]]
    for _ in range(20):
        obs.append(env.step(env.action_space.sample())[0])
    obs = np.array(obs)
    a1 = load_policy(out).predict(obs, deterministic=True)[0]
    a2 = load_policy(out, "sac").predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a1, a2)
    assert a1.shape == (len(obs), 4) and (np.abs(a1) <= 1).all()


def test_zero_residual_is_the_tables_lqg():
    """The agent's zero action is the table's "no road" LQG, with that row's tuned multipliers (an untuned LQG has
    another travel: the assertion fails against ``LQGController(base)``)."""
    from agents.tasks.active_preview.agent_env import make_agent_env
    from agents.tasks.active_preview.reward import BASE_LQ_ROW
    from agents.tasks.active_preview.tuning import load_weights

    for road in ("none", "estimated"):
        env = make_agent_env(road, duration_s=3.0)
        zero = type(
            "Zero", (), {"reset": lambda self: None, "act": lambda self, o, i: np.zeros(4, np.float32)}
        )()
        base = make_active_env("none", duration_s=3.0)
        a = active_metrics(zero, env, 1000)
        b = active_metrics(LQGController(base, weights=load_weights(BASE_LQ_ROW, 60.0)), base, 1000)
        assert a == pytest.approx(b, rel=1e-9)
        untuned = active_metrics(LQGController(base), base, 1000)
        assert a["rms_travel_m"] != pytest.approx(untuned["rms_travel_m"], rel=0.02)


def _mean_terms(env, action, seed=1000, steps=200):
    env.reset(seed=seed)
    total: dict[str, float] = {}
    for _ in range(steps):
        info = env.step(np.full(4, action, np.float32))[4]
        for k, v in info["reward_terms"].items():
            total[k] = total.get(k, 0.0) + v / steps
    return total


def test_agent_reward_penalises_travel_with_the_tuned_multipliers():
    """The agent's reward carries the LQ row's Lagrange multipliers: on the same trajectory its travel term is
    4·w_travel² times the env default's, and at the LQG's (passive-level) travel it outweighs Wk heave, so the
    agent cannot buy comfort with travel. With the env's default weights the travel term is ~1e-3 of the reward
    and the second assertion fails."""
    from agents.tasks.active_preview.agent_env import make_agent_env
    from agents.tasks.active_preview.reward import AGENT_LQ_ROW
    from agents.tasks.active_preview.tuning import load_weights

    for road in ("none", "estimated"):
        w = load_weights(AGENT_LQ_ROW[road], 60.0)
        tuned = _mean_terms(make_agent_env(road, duration_s=3.0), 0.0)
        default = _mean_terms(make_agent_env(road, constrained=False, duration_s=3.0), 0.0)
        assert tuned["heave_acc"] == pytest.approx(default["heave_acc"], rel=1e-9)  # same trajectory
        assert tuned["susp_travel"] == pytest.approx(4 * w["travel"] ** 2 * default["susp_travel"], rel=1e-9)
        assert tuned["susp_travel"] > 2.0 * tuned["heave_acc"]
    # a residual that pushes the suspension (1 kN on all corners) costs more in the constrained reward
    env, env0 = (
        make_agent_env("none", duration_s=3.0),
        make_agent_env("none", constrained=False, duration_s=3.0),
    )
    cost = lambda e, a: sum(_mean_terms(e, a).values())  # noqa: E731
    assert cost(env, 1.0) - cost(env, 0.0) > 10 * (cost(env0, 1.0) - cost(env0, 0.0))
    with pytest.raises(ValueError, match="one speed_kmh"):
        make_agent_env("none", speed_kmh=(30.0, 60.0))


def test_preview_error_and_shuffle_wrappers():
    from agents.tasks.active_preview.env import PreviewError, ShuffledPreview

    n_s = 15  # task sensors
    clean = make_active_env("true", duration_s=2.0)
    noisy = PreviewError(make_active_env("true", duration_s=2.0), 2e-3, seed=1)
    shuf = ShuffledPreview(make_active_env("true", duration_s=2.0), min_back_s=0.5, seed=1)
    outs = [e.reset(seed=5)[0] for e in (clean, noisy, shuf)]
    hist, diffs = [outs[0][n_s : n_s + 32]], []
    a = np.zeros(4, np.float32)
    for k in range(150):
        oc, on, os_ = (e.step(a)[0] for e in (clean, noisy, shuf))
        hist.append(oc[n_s : n_s + 32])
        diffs.append(on[n_s : n_s + 32] - oc[n_s : n_s + 32])
        np.testing.assert_array_equal(on[:n_s], oc[:n_s])
        np.testing.assert_array_equal(os_[-2:], oc[-2:])  # lag and speed untouched
        if k >= 50:  # a buffer of at least 0.5 s ago
            past = np.array(hist[: k + 1 - 50 + 1])
            assert np.any(np.all(np.isclose(past, os_[n_s : n_s + 32], atol=1e-7), axis=1))
    assert 1e-3 < np.std(diffs) < 3e-3


def _lagrangian(env):
    from agents.tasks.active_preview.reward import ActivePreviewReward

    hook = env.unwrapped.reward_hook
    assert isinstance(hook, ActivePreviewReward) and hook.step_size is not None
    return hook


def test_lagrangian_reference_is_the_passive_car_and_multipliers_follow_the_excess():
    """The passive reference of an episode equals the passive controller's RMS tire load and travel on the same
    road (independent: the active env driven by zero force); a policy that spends travel raises the travel
    multiplier, the LQG (tuned to passive) leaves it within a few %."""
    from agents.tasks.active_preview.agent_env import make_agent_env

    env = make_agent_env("true", duration_s=5.0, lagrangian_step=0.5)
    lag = _lagrangian(env)
    base = make_active_env("none", duration_s=5.0)
    passive = active_metrics(PassiveActor(), base, 1000)
    env.reset(seed=1000)
    assert np.sqrt(lag._ref["tire_load"]) == pytest.approx(passive["rel_dyn_tire_load"], rel=0.03)
    assert 0.1 * np.sqrt(lag._ref["susp_travel"]) == pytest.approx(passive["rms_travel_m"], rel=0.03)
    rng = np.random.default_rng(0)
    out = {}
    for sd in (0.0, 0.5):
        env.reset(seed=1000)
        lam0 = dict(lag.lam)
        done = False
        while not done:
            _, _, term, trunc, info = env.step(rng.normal(0.0, sd, 4).astype(np.float32))
            done = term or trunc
        out[sd] = info["lagrangian"]["ratios"]["susp_travel"], lag.lam["susp_travel"] / lam0["susp_travel"]
    assert abs(out[0.0][0] - 1) < 0.1 and abs(out[0.0][1] - 1) < 0.05
    assert out[0.5][0] > 1.5 and out[0.5][1] > 1.2


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_untrained_active_agent_is_the_lqg(tmp_path, algo):
    """zero_residual_init: before any update the deterministic policy outputs exactly zero, i.e. the LQG."""
    from agents.policy_io import load_policy
    from agents.tasks.active_preview.agent_env import make_agent_env
    from agents.train import train_agent

    out = tmp_path / f"{algo}.zip"
    over = {"learning_starts": 10_000} if algo == "sac" else {"n_steps": 64, "batch_size": 32, "n_epochs": 1,
                                                                "learning_rate": 0.0}  # fmt: skip
    train_agent(out, task="active-preview", road="none", algo=algo, seed=0, timesteps=64, progress=False,
                overrides=over, env_kwargs={"duration_s": 1.0})  # fmt: skip
    env = make_agent_env("none", duration_s=1.0)
    obs, _ = env.reset(seed=3)
    a = load_policy(out, algo).predict(np.stack([obs, obs + 0.5]), deterministic=True)[0]
    np.testing.assert_array_equal(a, np.zeros_like(a))


def test_selection_keeps_the_best_validated_policy(tmp_path):
    """With a learning rate that wrecks the actor, the policy kept is the best one on the validation roads: its
    return is the best in the recorded history, and it is the untrained zero residual (the LQG) when the history
    says step 0 won."""
    from agents.policy_io import load_policy
    from agents.tasks.active_preview.agent_env import make_agent_env
    from agents.tasks.active_preview.conditions import ACTIVE_TRAIN_ENV
    from agents.train import train_agent
    from agents.validation import episode_return

    out = tmp_path / "sac.zip"
    over = {"learning_starts": 50, "learning_rate": 0.3, "batch_size": 32, "select_every": 150}
    rec = train_agent(out, task="active-preview", road="none", algo="sac", seed=0, timesteps=450, progress=False,
                      overrides=over, env_kwargs={"duration_s": 1.0})  # fmt: skip
    sel = rec["selection"]
    steps = [h[0] for h in sel["history"]]
    assert steps[0] == 0 and len(steps) >= 4
    best = max(sel["history"], key=lambda h: h[1])
    assert sel["best_step"] == best[0]
    model = load_policy(out, "sac")
    env = make_agent_env("none", **{**ACTIVE_TRAIN_ENV, "duration_s": 1.0})  # the validation env
    score = np.mean([episode_return(model, env, s) for s in sel["seeds"]])
    assert score == pytest.approx(best[1], rel=1e-6, abs=1e-9)
    if sel["best_step"] == 0:
        obs, _ = env.reset(seed=3)
        np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], np.zeros(4, np.float32))


def test_clone_of_the_preview_lq_generalises_to_a_new_road():
    """Behaviour cloning (agents.tasks.active_preview.imitation): the SAC actor fitted to the teacher's residuals on
    two episodes predicts the teacher's residual on a third, unseen road with an error well below the residual's own
    size (an untrained actor's error is the residual's size: it outputs zero)."""
    from stable_baselines3 import SAC

    from agents.tasks.active_preview.agent_env import make_agent_env
    from agents.tasks.active_preview.imitation import clone_into_sac, teacher_rollouts

    kw = {"road_class": "B", "speed_kmh": 60.0, "duration_s": 4.0}
    obs, act = teacher_rollouts("true", [11, 12], kw)
    obs_new, act_new = teacher_rollouts("true", [13], kw)
    assert obs.shape == (2 * 400, make_agent_env("true", **kw).observation_space.shape[0]) and act.shape == (
        800,
        4,
    )
    model = SAC("MlpPolicy", make_agent_env("true", **kw), policy_kwargs={"net_arch": [64, 64]}, seed=0,
                device="cpu")  # fmt: skip
    losses = clone_into_sac(model, obs, act, epochs=60)
    assert losses[-1] < 0.3 * losses[0]
    pred = model.predict(obs_new, deterministic=True)[0]
    assert np.mean((pred - act_new) ** 2) < 0.5 * np.mean(act_new**2)
    with pytest.raises(ValueError, match="preview teacher"):
        teacher_rollouts("none", [1], kw)


def test_reward_hook_equals_the_env_weights_route():
    """The active reward hook (env default weights, multipliers applied to the unit terms) gives the reward of the
    env built with the multipliers as its own weights (the hook then only Wk-weights heave), to float rounding."""
    from agents.tasks.active_preview.agent_env import make_agent_env
    from agents.tasks.active_preview.reward import constraint_multipliers

    for road in ("none", "true"):
        hook_env = make_agent_env(road, duration_s=1.0)
        weights_env = make_agent_env(road, constrained=False, duration_s=1.0,
                                     reward_weights=constraint_multipliers(road, 60.0))  # fmt: skip
        assert hook_env.unwrapped.config.weights["susp_travel"] == 1.0  # the env's own weights untouched
        hook_env.reset(seed=1001)
        weights_env.reset(seed=1001)
        rng = np.random.default_rng(0)
        for _ in range(100):
            a = rng.uniform(-0.5, 0.5, 4).astype(np.float32)
            r1, r2 = hook_env.step(a)[1], weights_env.step(a)[1]
            assert r1 == pytest.approx(r2, rel=1e-12)


def test_research_policies_missing_is_a_one_line_error(tmp_path):
    from agents.policy_io import RESEARCH_POLICY_DIR, research_policy_dir

    assert research_policy_dir() == RESEARCH_POLICY_DIR  # the seeds of the source checkout
    with pytest.raises(ValueError, match=r"no research policies in .*research/policies/active") as err:
        research_policy_dir(tmp_path)
    assert "\n" not in str(err.value)
