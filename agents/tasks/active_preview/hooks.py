"""Training hooks of the active task (:class:`ActivePreviewHooks`): its own keys in the ``active-preview`` blocks
of ``agents/config/{sac,ppo}.yaml``.

* ``zero_init_log_std`` — :func:`zero_residual_init`: the policy starts at the zero residual (the LQG);
* ``lagrangian_step`` — the reward's multipliers follow a dual ascent during training
  (:class:`~agents.tasks.active_preview.reward.ActivePreviewReward`);
* ``select_every`` — keep the best policy on validation roads (:func:`agents.validation.best_on_validation`);
* ``bc_episodes`` — start SAC as a behaviour clone of the preview LQ (:mod:`~agents.tasks.active_preview.
  imitation`; with a preview only).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..spec import TrainingHooks

__all__ = ["BC_SEED_BASE", "ActivePreviewHooks", "zero_residual_init"]

#: Seeds of the teacher's episodes: 20000 + 100·seed + i (disjoint from training streams 0–4, validation 500–503
#: and the held-out evaluation 1000–1004).
BC_SEED_BASE = 20000


def zero_residual_init(model: Any, algo: str, log_std: float) -> None:
    """Start the policy at a zero action: the mean head's weights and bias set to zero and the log standard
    deviation to ``log_std``. For a residual on a base controller (the LQG) the untrained agent then *is* the base
    controller (deterministic prediction exactly zero) and explores around it with a small noise, instead of
    starting as a random force that the critic must first learn to undo.
    """
    import torch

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
            raise ValueError(f"unknown algorithm {algo!r}; choose one of ('sac', 'ppo')")


def _without_lagrangian(env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in env_kwargs.items() if k != "lagrangian_step"}


class ActivePreviewHooks(TrainingHooks):
    """The active task's training hooks (module docstring)."""

    keys = ("zero_init_log_std", "lagrangian_step", "select_every", "bc_episodes")

    def env_kwargs(self, options: Mapping[str, Any], env_kwargs: dict[str, Any]) -> dict[str, Any]:
        if options.get("lagrangian_step") is not None:
            env_kwargs.setdefault("lagrangian_step", float(options["lagrangian_step"]))
        return env_kwargs

    def callbacks(self, road: str, options: Mapping[str, Any], env_kwargs: Mapping[str, Any]) -> list[Any]:
        every = options.get("select_every")
        if not every:
            return []
        from ...validation import best_on_validation
        from .agent_env import make_agent_env

        val_kwargs = _without_lagrangian(env_kwargs)
        return [best_on_validation(lambda: make_agent_env(road, **val_kwargs), int(every))]

    def before_learning(
        self,
        model: Any,
        algo: str,
        road: str,
        seed: int,
        options: Mapping[str, Any],
        env_kwargs: Mapping[str, Any],
    ) -> dict[str, Any]:
        if options.get("zero_init_log_std") is not None:
            zero_residual_init(model, algo, options["zero_init_log_std"])
        episodes = options.get("bc_episodes")
        if not episodes or road == "none":
            return {}
        if algo != "sac":
            raise ValueError(f"bc_episodes is implemented for SAC only, got algo={algo!r}")
        from .imitation import clone_into_sac, teacher_rollouts

        seeds = [BC_SEED_BASE + 100 * seed + i for i in range(int(episodes))]
        obs, act = teacher_rollouts(road, seeds, dict(env_kwargs))
        losses = clone_into_sac(model, obs, act, seed=seed)
        return {"imitation": {"episodes": int(episodes), "seeds": seeds, "samples": len(obs),
                              "loss_first_last": [losses[0], losses[-1]], "target_ms": float(np.mean(act**2))}}  # fmt: skip

    def record(self, env: Any, options: Mapping[str, Any], callbacks: list[Any]) -> dict[str, Any]:
        base = env.unwrapped
        out: dict[str, Any] = {"reward_weights": {**base.config.weights, **base.reward_hook.lam0}}
        if callbacks:
            sel = callbacks[0]
            out["selection"] = {"every": int(options["select_every"]), "seeds": list(sel.env_seeds),
                                "best_step": sel.best_step, "history": sel.history}  # fmt: skip
        return out
