"""The spec of a task (:class:`Task`) and the hooks a task adds to the generic trainers (:class:`TrainingHooks`)."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Task", "TrainingHooks"]


class TrainingHooks:
    """What a task adds to the generic trainers (:mod:`agents.train`, :mod:`agents.rllib`); the defaults add
    nothing. ``options``: the task's own keys (:attr:`keys`) taken out of its hyperparameter block."""

    #: The task's own keys in its block of ``agents/config/<algo>.yaml`` (not SB3 keywords).
    keys: tuple[str, ...] = ()

    def env_kwargs(self, options: Mapping[str, Any], env_kwargs: dict[str, Any]) -> dict[str, Any]:
        """The training env's keywords."""
        return env_kwargs

    def callbacks(self, road: str, options: Mapping[str, Any], env_kwargs: Mapping[str, Any]) -> list[Any]:
        """SB3 callbacks run after the trainer's own (progress, checkpoints)."""
        return []

    def before_learning(
        self,
        model: Any,
        algo: str,
        road: str,
        seed: int,
        options: Mapping[str, Any],
        env_kwargs: Mapping[str, Any],
    ) -> dict[str, Any]:
        """Called once on a new (not resumed) model before learning; returns entries for the sidecar."""
        return {}

    def record(self, env: Any, options: Mapping[str, Any], callbacks: list[Any]) -> dict[str, Any]:
        """Entries for the sidecar after training."""
        return {}


@dataclass(frozen=True)
class Task:
    """A task: its env, its table and how it is trained.

    ``name``: the CLI name (``--task``); ``env_id``: its Gymnasium id (None: none); ``make_env(road,
    **settings, **env_kwargs)``: the training env (scaled observation, the task's reward); ``run_table(args)``:
    the body of ``road-env evaluate-agents --task NAME`` (exit code); ``hyperparams``: its block in
    ``agents/config/<algo>.yaml`` (None: not trainable); ``train_env_kwargs``: the training conditions;
    ``settings``: the ``train_agent`` keywords its ``make_env`` takes; ``hooks``: its training hooks.
    """

    name: str
    summary: str
    run_table: Callable[[argparse.Namespace], int]
    env_id: str | None = None
    make_env: Callable[..., Any] | None = None
    hyperparams: str | None = None
    train_env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    settings: tuple[str, ...] = ()
    hooks: TrainingHooks = field(default_factory=TrainingHooks)

    @property
    def trainable(self) -> bool:
        return self.make_env is not None and self.hyperparams is not None
