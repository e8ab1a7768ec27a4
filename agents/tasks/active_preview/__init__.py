"""The active-suspension task with a wheelbase preview of the front-road estimate (``docs/active_preview.md``).

The environment (:mod:`.env`: lagged force actuators, force compensation, preview wrappers), the RL env and its
factory for ``road_env/ActivePreview-v0`` (:mod:`.agent_env`), the reward hook (:mod:`.reward`: Wk heave, the
constrained tire/travel multipliers, their Lagrangian update), the references (:mod:`.lq_preview`, :mod:`.lqg`,
:mod:`.controllers`), the tuned multipliers (:mod:`.tuning`), the table's controllers (:mod:`.specs`) and rows
(:mod:`.table`), and the training hooks (:mod:`.hooks`, :mod:`.imitation`).
"""

from __future__ import annotations

import argparse
from typing import Any

from ..spec import Task
from .conditions import ACTIVE_TRAIN_ENV, ENV_ID
from .hooks import ActivePreviewHooks

__all__ = ["ENV_ID", "TASK"]


def _make_env(road: str = "none", **kwargs: Any) -> Any:
    from .agent_env import make_agent_env

    return make_agent_env(road, **kwargs)


def _run_table(args: argparse.Namespace) -> int:
    from .table import run_table

    return run_table(args)


TASK = Task(
    name="active-preview",
    summary="active-preview: the active-suspension preview ablation (residual force on the LQG when training; "
    "docs/active_preview.md)",
    run_table=_run_table,
    env_id=ENV_ID,
    make_env=_make_env,
    hyperparams="active-preview",
    train_env_kwargs=ACTIVE_TRAIN_ENV,
    hooks=ActivePreviewHooks(),
)
