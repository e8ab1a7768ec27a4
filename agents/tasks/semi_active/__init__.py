"""The semi-active task: env and reward (:mod:`.env`, :mod:`.reward`), classical controllers (:mod:`.controllers`),
the LQR oracle (:mod:`.lqr`) and the held-out table (:mod:`.table`, ``road-env evaluate-agents``)."""

from __future__ import annotations

import argparse
from typing import Any

from ..spec import Task

__all__ = ["ENV_ID", "TASK"]

#: Gymnasium id of the task (:func:`agents.tasks.semi_active.env.make_env`).
ENV_ID = "road_env/SemiActive-v0"


def _make_env(road: str = "none", **kwargs: Any) -> Any:
    from .env import make_task_env

    return make_task_env(road, **kwargs)


def _run_table(args: argparse.Namespace) -> int:
    from .table import run_table

    return run_table(args)


TASK = Task(
    name="semi-active",
    summary="semi-active: the semi-active agents table (default)",
    run_table=_run_table,
    env_id=ENV_ID,
    make_env=_make_env,
    hyperparams="road_env/FullCar-v0",
    settings=("residual", "reward", "action", "residual_scale"),
)
