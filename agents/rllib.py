"""RLlib training of any task's agents (PPO, SAC) with env runners on Ray.

The environments are registered for RLlib by name (:func:`register_envs`, ``ray.tune.registry.register_env``):
every ``road_env/...`` Gymnasium id (the task ids ``road_env/SemiActive-v0``, ``road_env/ActivePreview-v0``
included), built by ``gym.make(id, **env_config)``, and each trainable task's training env under
:func:`task_env_name` (``agents/<task>``; ``env_config`` = the keywords of the task's ``make_env``).
:func:`train_rllib` trains on a task's training env (or on a Gymnasium id, ``env_id``) with ``num_env_runners``
Ray workers sampling episodes (``0``: sampling in the learner's process), then saves the policy network (the
RLlib module) in a ``.zip`` next to a JSON sidecar of the same layout as :func:`agents.train.train_agent`'s,
with ``"backend": "rllib"``; :func:`agents.policy_io.load_policy` loads it as
:class:`agents.policy_io.RLlibPolicy`, whose ``predict(obs, deterministic=True)`` is SB3's. Ray is needed only
here (``pip install road-env[ray]``), imported when a function is called.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from road_env.atomic import atomic_path

from .policy_io import RLLIB_INSTALL, write_sidecar
from .tasks import TASKS, get_task

__all__ = ["RLLIB_ALGOS", "register_envs", "task_env_name", "train_rllib"]

RLLIB_ALGOS = ("ppo", "sac")


def task_env_name(task: str) -> str:
    """The RLlib name of a task's training env."""
    return f"agents/{task}"


def _task_env(task: str):
    def make(env_config: Any) -> Any:
        kw = dict(env_config)
        return get_task(task).make_env(kw.pop("road", "none"), **kw)

    return make


def _gym_env(env_id: str):
    def make(env_config: Any) -> Any:
        import gymnasium as gym

        import road_env  # noqa: F401  (registers the ids in this worker)

        return gym.make(env_id, **dict(env_config))

    return make


def register_envs() -> list[str]:
    """Register every ``road_env/...`` Gymnasium id and every trainable task's training env with RLlib;
    returns the names."""
    import gymnasium as gym

    import road_env  # noqa: F401  (registers the ids)

    try:
        from ray.tune.registry import register_env
    except ImportError:
        raise ValueError(RLLIB_INSTALL) from None
    names = sorted(k for k in gym.registry if k.startswith("road_env/"))
    for name in names:
        register_env(name, _gym_env(name))
    tasks = [n for n, t in TASKS.items() if t.trainable]
    for name in tasks:
        register_env(task_env_name(name), _task_env(name))
    return [*names, *(task_env_name(n) for n in tasks)]


def _config(
    algo: str, env: str, env_config: dict[str, Any], seed: int, num_env_runners: int, fast: bool
) -> Any:
    """The RLlib algorithm config: torch, the env registered as ``env``, ``num_env_runners`` Ray env runners, 64×64 networks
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
        cfg.environment(env=env, env_config=env_config)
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
    task: str = "semi-active",
    env_id: str | None = None,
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
    """Train ``algo`` on the training env of ``task`` (or, with ``env_id``, on that Gymnasium id with
    ``env_kwargs``) for ``iterations`` RLlib iterations with ``num_env_runners`` env runners (on the Ray cluster
    at ``ray_address``, else a local Ray instance); save the policy to ``out`` (``.zip``, atomically) and the
    sidecar ``out.json``; returns the sidecar record. ``residual``, ``reward``, ``action``, ``residual_scale``
    go to the task's env where it takes them (its ``settings``)."""
    try:
        import ray
    except ImportError:
        raise ValueError(RLLIB_INSTALL) from None
    if algo not in RLLIB_ALGOS:
        raise ValueError(f"unknown RLlib algorithm {algo!r}; choose one of {RLLIB_ALGOS}")
    spec = get_task(task)
    out = Path(out).with_suffix(".zip")
    given = {"residual": residual, "reward": reward, "action": action, "residual_scale": residual_scale}
    if env_id is not None:
        env, env_config = env_id, dict(env_kwargs or {})
    else:
        env = task_env_name(task)
        env_config = {"road": road, **{k: given[k] for k in spec.settings}, **spec.train_env_kwargs,
                      **(env_kwargs or {})}  # fmt: skip
    from road_env.parallel import connect

    t0 = time.perf_counter()
    started = connect(num_env_runners + 1, ray_address)  # the learner and each env runner take one CPU
    try:
        register_envs()
        algorithm = _config(algo, env, env_config, seed, num_env_runners, fast).build_algo()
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
        "task": task,
        **({"env_id": env_id} if env_id is not None else {}),
        "algo": algo,
        "road": road,
        **given,
        "seed": seed,
        "timesteps": steps,
        "iterations": iterations,
        "num_env_runners": num_env_runners,
        "train_s": round(time.perf_counter() - t0, 1),
        "env_kwargs": env_kwargs or {},
        "command": command,
    }
    write_sidecar(out, record)
    return record
