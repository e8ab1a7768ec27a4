"""RLlib training of the semi-active agents (PPO, SAC) with env runners on Ray, and the trained policy as an
SB3-like object for ``road-env evaluate-agents``.

The environments are registered for RLlib by name (:func:`register_envs`, ``ray.tune.registry.register_env``):
every ``road_env/...`` Gymnasium id, built by ``gym.make(id, **env_config)``, and :data:`TASK_ENV`, the
downstream task of :func:`agents.task.make_task_env` (``env_config`` = its keywords). :func:`train_rllib`
trains on the task env with ``num_env_runners`` Ray workers sampling episodes (``0``: sampling in the
learner's process), then saves the policy network (the RLlib module) in a ``.zip`` next to a JSON sidecar of
the same layout as :func:`agents.train.train_agent`'s, with ``"backend": "rllib"``; :func:`agents.train.
load_policy` loads it as :class:`RLlibPolicy`, whose ``predict(obs, deterministic=True)`` is SB3's. Ray is
needed only here (``pip install road-env[ray]``), imported when a function is called.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from road_env.atomic import atomic_path

from .task import make_task_env

__all__ = ["RLLIB_ALGOS", "TASK_ENV", "RLlibPolicy", "register_envs", "train_rllib"]

TASK_ENV = "road_env/SemiActiveTask-v0"
RLLIB_ALGOS = ("ppo", "sac")
_INSTALL = "RLlib is not installed: pip install road-env[ray]"


def _task_env(env_config: Any) -> Any:
    return make_task_env(**dict(env_config))


def _gym_env(env_id: str):
    def make(env_config: Any) -> Any:
        import gymnasium as gym

        import road_env  # noqa: F401  (registers the ids in this worker)

        return gym.make(env_id, **dict(env_config))

    return make


def register_envs() -> list[str]:
    """Register :data:`TASK_ENV` and every ``road_env/...`` Gymnasium id with RLlib; returns the names."""
    import gymnasium as gym

    try:
        from ray.tune.registry import register_env
    except ImportError:
        raise ValueError(_INSTALL) from None
    names = sorted(k for k in gym.registry if k.startswith("road_env/"))
    for name in names:
        register_env(name, _gym_env(name))
    register_env(TASK_ENV, _task_env)
    return [*names, TASK_ENV]


def _config(algo: str, env_config: dict[str, Any], seed: int, num_env_runners: int, fast: bool) -> Any:
    """The RLlib algorithm config: torch, the task env, ``num_env_runners`` Ray env runners, 64×64 networks
    (as the SB3 agents), gamma 0.95 (the SB3 YAML's PPO value); ``fast`` shrinks the batches (CI smoke run)."""
    if algo == "ppo":
        from ray.rllib.algorithms.ppo import PPOConfig

        cfg = PPOConfig().training(
            gamma=0.95,
            lambda_=0.9,
            lr=3e-4,
            train_batch_size_per_learner=256 if fast else 4000,
            minibatch_size=64 if fast else 250,
            num_epochs=2 if fast else 10,
        )
    elif algo == "sac":
        from ray.rllib.algorithms.sac import SACConfig

        cfg = SACConfig().training(
            gamma=0.99,
            actor_lr=3e-4,
            critic_lr=3e-4,
            alpha_lr=3e-4,
            train_batch_size_per_learner=64 if fast else 256,
            num_steps_sampled_before_learning_starts=128 if fast else 1000,
            replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": 100_000},
        )
    else:
        raise ValueError(f"unknown RLlib algorithm {algo!r}; choose one of {RLLIB_ALGOS}")
    return (
        cfg.environment(env=TASK_ENV, env_config=env_config)
        .framework("torch")
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=1,
            rollout_fragment_length=64 if fast else "auto",
        )
        .rl_module(model_config={"fcnet_hiddens": [64, 64]})
        .debugging(seed=seed)
    )


def train_rllib(
    out: str | os.PathLike[str],
    *,
    algo: str = "ppo",
    road: str = "none",
    residual: str | None = None,
    reward: str = "wk",
    action: str = "damping",
    residual_scale: float = 1.0,
    seed: int = 0,
    iterations: int = 10,
    num_env_runners: int = 2,
    env_kwargs: dict[str, Any] | None = None,
    fast: bool = False,
    ray_address: str | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """Train ``algo`` on the task env for ``iterations`` RLlib iterations with ``num_env_runners`` env runners
    (on the Ray cluster at ``ray_address``, else a local Ray instance); save the policy to ``out`` (``.zip``,
    atomically) and the sidecar ``out.json``; returns the sidecar record."""
    try:
        import ray
    except ImportError:
        raise ValueError(_INSTALL) from None
    if algo not in RLLIB_ALGOS:
        raise ValueError(f"unknown RLlib algorithm {algo!r}; choose one of {RLLIB_ALGOS}")
    out = Path(out).with_suffix(".zip")
    task = {
        "road": road,
        "residual": residual,
        "reward": reward,
        "action": action,
        "residual_scale": residual_scale,
        **(env_kwargs or {}),
    }
    from road_env.parallel import connect

    t0 = time.perf_counter()
    started = connect(num_env_runners + 1, ray_address)  # the learner and each env runner take one CPU
    try:
        register_envs()
        algorithm = _config(algo, task, seed, num_env_runners, fast).build_algo()
        steps = 0
        for _ in range(iterations):
            result = algorithm.train()
            steps = int(result.get("num_env_steps_sampled_lifetime", steps))
        with tempfile.TemporaryDirectory() as tmp:
            algorithm.get_module().save_to_path(Path(tmp) / "module")
            with atomic_path(out, suffix=".zip") as dst:
                shutil.move(shutil.make_archive(str(Path(tmp) / "policy"), "zip", Path(tmp) / "module"), dst)
        algorithm.stop()
    finally:
        if started:
            ray.shutdown()
    record = {
        "file": out.name,
        "backend": "rllib",
        "algo": algo,
        "road": road,
        "residual": residual,
        "reward": reward,
        "action": action,
        "residual_scale": residual_scale,
        "seed": seed,
        "timesteps": steps,
        "iterations": iterations,
        "num_env_runners": num_env_runners,
        "train_s": round(time.perf_counter() - t0, 1),
        "env_kwargs": env_kwargs or {},
        "command": command,
    }
    with atomic_path(out.with_suffix(".json"), suffix=".json") as side:
        Path(side).write_text(json.dumps(record, indent=2, default=str) + "\n")
    return record


class RLlibPolicy:
    """A saved RLlib policy with SB3's ``predict(obs, deterministic=True) -> (action, None)``.

    The network's deterministic action (the mean; for SAC the squashed mean) is clipped to [-1, 1] and mapped
    onto the action space's bounds, as RLlib's own env runners do (``normalize_actions``).
    """

    def __init__(self, module: Any, low: np.ndarray, high: np.ndarray) -> None:
        self.module, self.low, self.high = module, low, high
        self.dist_cls = module.get_inference_action_dist_cls()

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> RLlibPolicy:
        """Load the ``.zip`` written by :func:`train_rllib` (no Ray instance is started)."""
        try:
            from ray.rllib.core.rl_module.rl_module import RLModule
        except ImportError:
            raise ValueError(_INSTALL) from None
        with tempfile.TemporaryDirectory() as tmp:
            shutil.unpack_archive(str(path), tmp, "zip")
            module = RLModule.from_checkpoint(tmp)
        space = module.action_space
        return cls(module, np.asarray(space.low, np.float64), np.asarray(space.high, np.float64))

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        import torch

        with torch.no_grad():
            batch = {"obs": torch.as_tensor(np.asarray(obs, np.float32)[None])}
            logits = self.module.forward_inference(batch)["action_dist_inputs"]
            dist = self.dist_cls.from_logits(logits)
            a = (dist.to_deterministic() if deterministic else dist).sample()[0].numpy()
        a = np.clip(a.astype(np.float64), -1.0, 1.0)
        return (self.low + (a + 1.0) * (self.high - self.low) / 2.0).astype(np.float32), None
