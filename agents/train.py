"""SB3 training of any task's agents (SAC, PPO) with YAML hyperparameters, progress bar, periodic atomic
checkpoints and ``resume``.

Hyperparameters: ``agents/config/<algo>.yaml``, one block per task (the task's ``hyperparams`` key, rl-zoo
style); ``overrides`` replace single keys. A task's own keys in its block (its training hooks' ``keys``) are
taken out before SB3 sees the block and handed to its hooks (:class:`agents.tasks.spec.TrainingHooks`).
Checkpoints: ``<out>.ckpt.zip`` (model) and, for SAC, ``<out>.ckpt.replay.pkl`` (replay buffer), each written
atomically every ``checkpoint_every`` steps; ``resume=True`` continues from them. The final policy is saved to
``<out>`` (atomically) with a JSON sidecar ``<out>.json`` (command settings, seed, steps, wall time).
"""

from __future__ import annotations

import copy
import os
import time
from pathlib import Path
from typing import Any

import yaml

from .policy_io import ALGOS, algo_class, atomic_save, write_sidecar
from .tasks import get_task, trainable_tasks
from .tasks.spec import Task

__all__ = ["ALGOS", "CONFIG_DIR", "load_hyperparams", "save_checkpoint", "train_agent"]

CONFIG_DIR = Path(__file__).with_name("config")


def load_hyperparams(
    algo: str, key: str = "road_env/FullCar-v0", overrides: dict[str, Any] | None = None
) -> dict:
    """Hyperparameters of ``algo`` for the block ``key`` (a task's ``hyperparams``: an env id or a task name)
    of ``agents/config/<algo>.yaml`` (plus ``overrides``)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {ALGOS}")
    table = yaml.safe_load((CONFIG_DIR / f"{algo}.yaml").read_text())
    if key not in table:
        raise ValueError(f"no {algo} hyperparameters for {key!r}; have {list(table)}")
    hp = dict(table[key])
    hp.update(overrides or {})
    return hp


def save_checkpoint(model: Any, ckpt: Path, algo: str) -> None:
    """Atomic checkpoint: model (and SAC replay buffer)."""
    if algo == "sac":
        atomic_save(model.save_replay_buffer, ckpt.with_suffix(".replay.pkl"))
    atomic_save(model.save, ckpt)


def _progress_callback(total: int, ckpt: Path, every: int, progress: bool, algo: str) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class _CB(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = None
            if progress:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, initial=self.model.num_timesteps, unit="step", desc="train")
            self.last = self.model.num_timesteps

        def _on_step(self) -> bool:
            n = self.model.num_timesteps
            if self.bar is not None:
                self.bar.update(n - self.bar.n)
            if every and n - self.last >= every:
                self.last = n
                save_checkpoint(self.model, ckpt, algo)
            return True

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return _CB()


def _split_hyperparams(
    task: Task, algo: str, timesteps: int | None, overrides: dict[str, Any] | None
) -> tuple[dict[str, Any], dict[str, Any], str, int]:
    """(SB3 keywords, the task's own options, policy class name, total steps) of the task's block."""
    hp = load_hyperparams(algo, task.hyperparams or "", overrides)
    options = {k: hp.pop(k) for k in task.hooks.keys if k in hp}
    n_timesteps = hp.pop("n_timesteps", None)
    total = int(timesteps if timesteps is not None else n_timesteps)
    policy = hp.pop("policy", "MlpPolicy")
    return hp, options, policy, total


def _model(
    cls: Any, policy: str, env: Any, hp: dict[str, Any], seed: int, ckpt: Path, resume: bool, algo: str
):
    """(model, resumed): the checkpoint next to ``out`` when resuming and present, else a new model."""
    if resume and ckpt.exists():
        model = cls.load(ckpt, env=env, device="cpu")
        replay = ckpt.with_suffix(".replay.pkl")
        if algo == "sac" and replay.exists():
            model.load_replay_buffer(replay)
        return model, True
    return cls(policy, env, seed=seed, device="cpu", verbose=0, **hp), False


def train_agent(
    out: str | os.PathLike[str],
    *,
    road: str = "none",
    algo: str = "sac",
    residual: str | None = None,
    reward: str = "wk",
    action: str = "damping",
    residual_scale: float = 1.0,
    seed: int = 0,
    timesteps: int | None = None,
    overrides: dict[str, Any] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    checkpoint_every: int = 10000,
    resume: bool = False,
    progress: bool = True,
    command: str | None = None,
    task: str = "semi-active",
) -> dict[str, Any]:
    """Train one agent of ``task`` (a name in :data:`agents.tasks.TASKS`); returns the sidecar record (also
    written to ``<out>.json``). ``residual``, ``reward``, ``action``, ``residual_scale`` go to the task's env
    where it takes them (its ``settings``; the semi-active task); ``env_kwargs`` add to its training
    conditions."""
    import torch
    from stable_baselines3.common.monitor import Monitor

    spec = get_task(task)
    if not spec.trainable:
        raise ValueError(f"task {task!r} has no agents to train; trainable tasks: {trainable_tasks()}")
    torch.set_num_threads(1)
    out = Path(out)
    if out.suffix != ".zip":
        out = out.with_suffix(".zip")
    ckpt = out.with_name(out.stem + ".ckpt.zip")
    hp, options, policy, total = _split_hyperparams(spec, algo, timesteps, overrides)
    hp_record = copy.deepcopy(hp)  # SB3 edits policy_kwargs in place
    given = {"residual": residual, "reward": reward, "action": action, "residual_scale": residual_scale}
    settings = {k: given[k] for k in spec.settings}
    env_kwargs = spec.hooks.env_kwargs(options, {**spec.train_env_kwargs, **(env_kwargs or {})})
    callbacks = spec.hooks.callbacks(road, options, env_kwargs)
    env = Monitor(spec.make_env(road, **settings, **env_kwargs))  # type: ignore[misc]
    env.reset(seed=seed)
    env.action_space.seed(seed)
    t0 = time.perf_counter()
    model, resumed = _model(algo_class(algo), policy, env, hp, seed, ckpt, resume, algo)
    extra = {} if resumed else spec.hooks.before_learning(model, algo, road, seed, options, env_kwargs)
    remaining = max(0, total - model.num_timesteps)
    if remaining:  # the task's callbacks last: a model selection puts the best weights back at the end
        model.learn(remaining, callback=[_progress_callback(total, ckpt, checkpoint_every, progress, algo),
                                         *callbacks], reset_num_timesteps=not resumed)  # fmt: skip
    wall = time.perf_counter() - t0
    atomic_save(model.save, out)
    record = {
        "file": out.name,
        "task": task,
        "algo": algo,
        "road": road,
        **given,
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "train_s": round(wall, 1),
        "hyperparams": {**hp_record, "policy": policy, **options},
        "env_kwargs": env_kwargs,
        **spec.hooks.record(env, options, callbacks),
        **extra,
        "command": command,
        "torch_threads": 1,
    }
    write_sidecar(out, record)
    env.close()
    return record
