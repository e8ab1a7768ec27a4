"""SB3 training of the semi-active agents (SAC, PPO) with YAML hyperparameters, progress bar, periodic atomic
checkpoints and ``resume``.

Hyperparameters: ``agents/config/<algo>.yaml``, one block per env id (rl-zoo style); ``overrides`` replace
single keys. Checkpoints: ``<out>.ckpt.zip`` (model) and, for SAC, ``<out>.ckpt.replay.pkl`` (replay buffer),
each written to a temporary file then renamed, every ``checkpoint_every`` steps; ``resume=True`` continues
from them. The final policy is saved to ``<out>`` (atomically) with a JSON sidecar ``<out>.json`` (command
settings, seed, steps, wall time).
"""

from __future__ import annotations

import copy
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from road_env.atomic import atomic_path

from .task import ENV_ID, make_task_env

__all__ = [
    "ACTIVE_TRAIN_ENV",
    "ALGOS",
    "CONFIG_DIR",
    "TASKS",
    "load_hyperparams",
    "load_policy",
    "train_agent",
    "zero_residual_init",
]

CONFIG_DIR = Path(__file__).with_name("config")
ALGOS = ("sac", "ppo")
TASKS = ("semi-active", "active-preview")
#: Training conditions of the active task (class B and C, 60 km/h, 10 s episodes).
ACTIVE_TRAIN_ENV: dict[str, Any] = {"road_class": ("B", "C"), "speed_kmh": 60.0, "duration_s": 10.0}


def load_hyperparams(algo: str, env_id: str = ENV_ID, overrides: dict[str, Any] | None = None) -> dict:
    """Hyperparameters of ``algo`` for ``env_id`` (an env id, or the task name ``"active-preview"``) from
    ``agents/config/<algo>.yaml`` (plus ``overrides``)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {ALGOS}")
    table = yaml.safe_load((CONFIG_DIR / f"{algo}.yaml").read_text())
    if env_id not in table:
        raise ValueError(f"no {algo} hyperparameters for {env_id!r}; have {list(table)}")
    hp = dict(table[env_id])
    hp.update(overrides or {})
    return hp


def _algo_class(algo: str):
    from stable_baselines3 import PPO, SAC

    return {"sac": SAC, "ppo": PPO}[algo]


def _atomic(save: Any, path: Path) -> None:
    """Call ``save(tmp)`` on a temporary path in the same folder, then rename it to ``path`` (atomic)."""
    with atomic_path(path, suffix=path.suffix) as tmp:
        save(str(tmp))


def _callback(total: int, ckpt: Path, every: int, progress: bool, algo: str):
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


#: Seeds of the teacher's episodes: 20000 + 100·seed + i (disjoint from training streams 0–4, validation 500–503
#: and the held-out evaluation 1000–1004).
BC_SEED_BASE = 20000


def _imitate(model: Any, algo: str, road: str, episodes: int, seed: int, env_kwargs: dict) -> dict[str, Any]:
    """Clone the preview LQ into the actor before training (:mod:`agents.active.imitation`)."""
    from .active.imitation import clone_into_sac, teacher_rollouts

    if algo != "sac":
        raise ValueError(f"bc_episodes is implemented for SAC only, got algo={algo!r}")
    seeds = [BC_SEED_BASE + 100 * seed + i for i in range(episodes)]
    obs, act = teacher_rollouts(road, seeds, env_kwargs)
    losses = clone_into_sac(model, obs, act, seed=seed)
    return {"episodes": episodes, "seeds": seeds, "samples": len(obs), "loss_first_last": [losses[0], losses[-1]],
            "target_ms": float(np.mean(act**2))}  # fmt: skip


def _selection_record(selector: Any, every: Any) -> dict[str, Any]:
    """What :func:`agents.validation.best_on_validation` kept, for the sidecar."""
    return {
        "every": int(every),
        "seeds": list(selector.env_seeds),
        "best_step": selector.best_step,
        "history": selector.history,
    }


def zero_residual_init(model: Any, algo: str, log_std: float) -> None:
    """Start the policy at a zero action: the mean head's weights and bias set to zero and the log standard
    deviation to ``log_std``. For a residual on a base controller (the active task's LQG) the untrained agent then
    *is* the base controller (deterministic prediction exactly zero) and explores around it with a small noise,
    instead of starting as a random force that the critic must first learn to undo.
    """
    with torch.no_grad():
        if algo == "sac":
            mu, ls = model.actor.mu, model.actor.log_std
            mu.weight.zero_()
            mu.bias.zero_()
            ls.weight.zero_()
            ls.bias.fill_(float(log_std))
        elif algo == "ppo":
            net = model.policy.action_net
            net.weight.zero_()
            net.bias.zero_()
            model.policy.log_std.fill_(float(log_std))
        else:
            raise ValueError(f"unknown algorithm {algo!r}; choose one of {ALGOS}")


def save_checkpoint(model: Any, ckpt: Path, algo: str) -> None:
    """Atomic checkpoint: model (and SAC replay buffer)."""
    if algo == "sac":
        _atomic(model.save_replay_buffer, ckpt.with_suffix(".replay.pkl"))
    _atomic(model.save, ckpt)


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
    """Train one agent; returns the sidecar record (also written to ``<out>.json``). ``task``: one of
    :data:`TASKS` (``"active-preview"``: :func:`agents.active.agent_env.make_agent_env`, training conditions
    :data:`ACTIVE_TRAIN_ENV`; ``residual``, ``reward``, ``action`` are then not used)."""
    from stable_baselines3.common.monitor import Monitor

    torch.set_num_threads(1)
    out = Path(out)
    if out.suffix != ".zip":
        out = out.with_suffix(".zip")
    ckpt = out.with_name(out.stem + ".ckpt.zip")
    hp = load_hyperparams(algo, "active-preview" if task == "active-preview" else ENV_ID, overrides)
    zero_init = hp.pop("zero_init_log_std", None)  # ours, not an SB3 keyword (zero_residual_init)
    lagrangian = hp.pop("lagrangian_step", None)  # ours: agents.active.lagrangian (active task)
    select_every = hp.pop("select_every", None)  # ours: agents.validation (active task)
    bc_episodes = hp.pop(
        "bc_episodes", None
    )  # ours: agents.active.imitation (active task, SAC, with a preview)
    imitation: dict[str, Any] | None = None
    total = int(timesteps if timesteps is not None else hp.pop("n_timesteps"))
    hp.pop("n_timesteps", None)
    policy = hp.pop("policy", "MlpPolicy")
    hp_record = copy.deepcopy(hp)  # SB3 edits policy_kwargs in place
    selector = None
    if task == "active-preview":  # the active task: a residual on the LQG (agents.active.agent_env)
        from .active.agent_env import make_agent_env

        env_kwargs = {**ACTIVE_TRAIN_ENV, **(env_kwargs or {})}
        if lagrangian is not None:
            env_kwargs.setdefault("lagrangian_step", float(lagrangian))
        env = Monitor(make_agent_env(road, **env_kwargs))
        reward_weights = dict(env.unwrapped.config.weights)  # the constrained reward's multipliers
        if select_every:
            from .validation import best_on_validation

            val_kwargs = {k: v for k, v in env_kwargs.items() if k != "lagrangian_step"}
            selector = best_on_validation(lambda: make_agent_env(road, **val_kwargs), int(select_every))
    elif task == "semi-active":
        reward_weights = None
        env = Monitor(
            make_task_env(
                road,
                residual=residual,
                reward=reward,
                action=action,
                residual_scale=residual_scale,
                **(env_kwargs or {}),
            )
        )
    else:
        raise ValueError(f"unknown task {task!r}; valid tasks: {TASKS}")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    cls = _algo_class(algo)
    t0 = time.perf_counter()
    if resume and ckpt.exists():
        model = cls.load(ckpt, env=env, device="cpu")
        replay = ckpt.with_suffix(".replay.pkl")
        if algo == "sac" and replay.exists():
            model.load_replay_buffer(replay)
        reset_num = False
    else:
        model = cls(policy, env, seed=seed, device="cpu", verbose=0, **hp)
        if zero_init is not None:
            zero_residual_init(model, algo, zero_init)
        if bc_episodes and task == "active-preview" and road != "none":
            imitation = _imitate(model, algo, road, int(bc_episodes), seed, env_kwargs or {})
        reset_num = True
    remaining = max(0, total - model.num_timesteps)
    if remaining:
        callbacks = [_callback(total, ckpt, checkpoint_every, progress, algo)]
        if selector is not None:  # last: at the end it puts the best validated weights back
            callbacks.append(selector)
        model.learn(remaining, callback=callbacks, reset_num_timesteps=reset_num)
    wall = time.perf_counter() - t0
    _atomic(model.save, out)
    record = {
        "file": out.name,
        "task": task,
        "algo": algo,
        "road": road,
        "residual": residual,
        "reward": reward,
        "action": action,
        "residual_scale": residual_scale,
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "train_s": round(wall, 1),
        "hyperparams": {
            **hp_record,
            "policy": policy,
            **({"zero_init_log_std": zero_init} if zero_init is not None else {}),
        },
        "env_kwargs": env_kwargs or {},
        **({"reward_weights": reward_weights} if reward_weights else {}),
        **({"selection": _selection_record(selector, select_every)} if selector is not None else {}),
        **({"imitation": imitation} if imitation is not None else {}),
        "command": command,
        "torch_threads": 1,
    }
    side = out.with_suffix(".json")
    _atomic(lambda p: Path(p).write_text(json.dumps(record, indent=2, default=str) + "\n"), side)
    env.close()
    return record


def policy_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The JSON sidecar of a saved policy (empty when there is none)."""
    side = Path(path).with_suffix(".json")
    if not side.exists():
        import warnings

        warnings.warn(f"{side} missing: policy settings (algo, residual controller) unknown", stacklevel=2)
        return {}
    return json.loads(side.read_text())


def load_policy(path: str | os.PathLike[str], algo: str | None = None):
    """Load a saved SB3 policy (algorithm from the JSON sidecar when not given), or an RLlib one (sidecar
    ``"backend": "rllib"``) as :class:`agents.rllib.RLlibPolicy`."""
    path = Path(path)
    side = path.with_suffix(".json")
    info = json.loads(side.read_text()) if side.exists() else {}
    if info.get("backend") == "rllib":  # trained by `train-agent --backend rllib` (agents.rllib)
        from .rllib import RLlibPolicy

        return RLlibPolicy.load(path)
    return _algo_class(algo or info.get("algo", "sac")).load(path, device="cpu")
