"""The task ids: Gymnasium's and SB3's env checkers, the vector form, and SB3 / RLlib learning from ``gym.make``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import road_env  # noqa: F401  (registers the ids)

TASK_IDS = ("road_env/SemiActive-v0", "road_env/ActivePreview-v0")
SHORT = {"duration_s": 1.0}


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_gymnasium_and_sb3_checkers_pass(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, **SHORT)
    check_env(env, skip_render_check=True)  # the whole task stack (it warns that the env is wrapped)
    sb3_check_env(gym.make(env_id, **SHORT), warn=True)


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_vector_form(env_id):
    envs = gym.make_vec(env_id, 3, **SHORT)
    obs, _ = envs.reset(seed=[1, 2, 3])
    single = gym.make(env_id, **SHORT)
    assert obs.shape == (3, *single.observation_space.shape)
    first, _ = single.reset(seed=2)
    np.testing.assert_allclose(obs[1], first)  # the sub-envs are the single env
    for _ in range(5):
        obs, r, *_ = envs.step(envs.action_space.sample())
    assert r.shape == (3,) and np.isfinite(r).all()
    envs.close()


def test_the_ids_are_the_tasks_envs_in_si_units():
    """SemiActive-v0 is the trained agents' env without the fixed scaling; the passive ids are unchanged."""
    from agents.observation import SCALES, SENSORS
    from agents.tasks.semi_active.env import make_task_env

    a, b = gym.make(TASK_IDS[0], **SHORT), make_task_env("none", **SHORT)
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    n = len(SENSORS)
    np.testing.assert_allclose(oa[:n] / SCALES, ob[:n], rtol=1e-6)
    for _ in range(20):
        act = np.full(4, 0.3, np.float32)
        ra, rb = a.step(act)[1], b.step(act)[1]
        assert ra == rb  # the same reward hook
    passive = gym.make("road_env/FullCar-v0")
    assert passive.action_space == gym.spaces.Discrete(1) and passive.unwrapped.reward_hook is None


def _start_at(model, algo: str, action: float) -> None:
    """Put the untrained policy at a constant action (deterministic output ``action`` everywhere)."""
    with torch.no_grad():
        if algo == "ppo":
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.fill_(action)
        else:
            model.actor.mu.weight.zero_()
            model.actor.mu.bias.fill_(float(np.arctanh(action)))


def _score(model, env_id: str, seeds=(1000, 1001, 1002)) -> float:
    env = gym.make(env_id, **SHORT)
    total = 0.0
    for s in seeds:
        obs, _ = env.reset(seed=s)
        done = False
        while not done:
            obs, r, term, trunc, _ = env.step(model.predict(obs, deterministic=True)[0])
            total += float(r)
            done = term or trunc
    return total / len(seeds)


LEARN = {
    "ppo": ({"n_steps": 200, "batch_size": 100, "n_epochs": 10, "learning_rate": 3e-3}, 2000),
    "sac": ({"learning_starts": 200, "batch_size": 64, "learning_rate": 1e-3}, 1200),
}


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("env_id", TASK_IDS)
def test_sb3_learns_from_the_id(env_id, algo):
    """Started at a constant, poor action (stiff dampers; a 800 N push on every corner), a short training from
    ``gym.make(id)`` improves the return on held-out seeds (it fails if the agent learns nothing)."""
    from stable_baselines3 import PPO, SAC

    torch.manual_seed(0)
    kw, steps = LEARN[algo]
    cls = {"ppo": PPO, "sac": SAC}[algo]
    model = cls("MlpPolicy", gym.make(env_id, **SHORT), seed=0, device="cpu", **kw)
    _start_at(model, algo, 0.8)
    before = _score(model, env_id)
    model.learn(steps)
    after = _score(model, env_id)
    assert after > before + 0.01 * abs(before), (
        before,
        after,
    )  # deterministic: the same roads before and after


@pytest.mark.slow
def test_rllib_trains_from_the_id(tmp_path):
    pytest.importorskip("ray.rllib")
    from agents.policy_io import load_policy
    from agents.rllib import train_rllib

    out = tmp_path / "ppo_active.zip"
    rec = train_rllib(out, env_id="road_env/ActivePreview-v0", algo="ppo", iterations=1, num_env_runners=0,
                      fast=True, env_kwargs=SHORT)  # fmt: skip
    assert rec["env_id"] == "road_env/ActivePreview-v0" and rec["timesteps"] > 0
    policy = load_policy(out)
    env = gym.make("road_env/ActivePreview-v0", **SHORT)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert env.action_space.contains(action)
