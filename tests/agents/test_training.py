"""Short SB3 runs: save / load / predict identically, atomic checkpoints and resume; the CLI commands."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from agents.cli import COMMANDS
from agents.policy_io import load_policy
from agents.tasks.semi_active.env import make_task_env
from agents.train import load_hyperparams, train_agent

ENV = {"duration_s": 0.5}


def _obs(road: str) -> np.ndarray:
    env = make_task_env(road, **ENV)
    obs = [env.reset(seed=3)[0]]
    for _ in range(20):
        obs.append(env.step(env.action_space.sample())[0])
    return np.array(obs)


@pytest.mark.parametrize(("algo", "road"), [("sac", "estimated"), ("ppo", "true")])
def test_short_training_saves_loads_predicts(semi_active_policies, algo, road):
    out, rec = semi_active_policies[algo, road]
    assert out.exists() and rec["timesteps"] >= 128
    side = json.loads(out.with_suffix(".json").read_text())
    assert (
        side["seed"] == 1 and side["algo"] == algo and side["road"] == road and side["task"] == "semi-active"
    )
    assert out.stat().st_size < 1_000_000
    obs = _obs(road)
    model = load_policy(out)
    a1 = model.predict(obs, deterministic=True)[0]
    a2 = load_policy(out, algo).predict(obs, deterministic=True)[0]
    np.testing.assert_array_equal(a1, a2)
    assert a1.shape == (len(obs), 4) and (np.abs(a1) <= 1).all()
    assert not list(out.parent.glob(".*tmp*"))  # no temporary files left behind


def test_checkpoint_and_resume(tmp_path):
    out = tmp_path / "sac.zip"
    over = {"learning_starts": 20, "batch_size": 16}
    kw = {"road": "none", "algo": "sac", "seed": 0, "overrides": over, "env_kwargs": ENV, "progress": False}
    train_agent(out, timesteps=100, checkpoint_every=50, **kw)
    ckpt = tmp_path / "sac.ckpt.zip"
    assert ckpt.exists() and (tmp_path / "sac.ckpt.replay.pkl").exists()
    rec = train_agent(out, timesteps=160, checkpoint_every=50, resume=True, **kw)
    assert 160 <= rec["timesteps"] < 200  # continued from the checkpoint, not from 0 (nor from 100 + 160)


def test_hyperparams_yaml():
    for algo in ("sac", "ppo"):
        hp = load_hyperparams(algo)
        assert hp["policy"] == "MlpPolicy" and hp["n_timesteps"] > 0
    with pytest.raises(ValueError, match="unknown algorithm"):
        load_hyperparams("dqn")


def test_every_trainable_task_has_hyperparameters_and_hooks_take_their_keys():
    from agents.tasks import TASKS, get_task

    for task in TASKS.values():
        if not task.trainable:
            continue
        for algo in ("sac", "ppo"):
            hp = load_hyperparams(algo, task.hyperparams)
            own = {k for k in hp if k in task.hooks.keys}
            from stable_baselines3 import PPO, SAC

            sb3 = set(hp) - own - {"n_timesteps", "policy"}
            import inspect

            valid = set(inspect.signature({"sac": SAC, "ppo": PPO}[algo].__init__).parameters)
            assert sb3 <= valid, (task.name, algo, sb3 - valid)  # every other key is an SB3 keyword
    with pytest.raises(ValueError, match="valid tasks"):
        get_task("parking")


def _command(name):
    cmd = next(c for c in COMMANDS if c.name == name)
    parser = argparse.ArgumentParser()
    cmd.configure(parser)
    return cmd, parser


def test_cli_train_agent(tmp_path, capsys):
    cmd, parser = _command("train-agent")
    out = tmp_path / "p.zip"
    args = parser.parse_args(
        [
            "--out",
            str(out),
            "--timesteps",
            "64",
            "--set",
            "learning_starts=32",
            "--set",
            "batch_size=16",
            "--no-progress",
            "--seed",
            "2",
        ]
    )
    assert cmd.run(args) == 0 and out.exists()


@pytest.mark.slow
def test_cli_evaluate_agents_quick(tmp_path, capsys):
    cmd, parser = _command("evaluate-agents")
    path = tmp_path / "eval.json"
    assert cmd.run(parser.parse_args(["--quick", "--json", str(path)])) == 0
    data = json.loads(path.read_text())
    rows = data["rows"]
    names = {r["controller"] for r in rows}
    assert {"passive", "skyhook", "groundhook", "hybrid"} <= names
    for r in rows:
        for key in (
            "controller",
            "road_class",
            "speed_kmh",
            "wk_rms_heave",
            "rms_pitch_acc",
            "rel_dyn_tire_load",
            "rms_travel_m",
        ):
            assert key in r
    assert {(r["road_class"], r["speed_kmh"]) for r in rows} >= {("B", 60.0), ("C", 60.0)}
    assert "wk_rms_heave" in capsys.readouterr().out
