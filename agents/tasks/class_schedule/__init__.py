"""Where the road class matters: skyhook with the gain of the estimated class (:mod:`.schedule`) and its table
(:mod:`.table`, ``road-env evaluate-agents --task class-schedule``)."""

from __future__ import annotations

import argparse

from ..spec import Task

__all__ = ["TASK"]


def _run_table(args: argparse.Namespace) -> int:
    from .table import run_table

    return run_table(args)


TASK = Task(
    name="class-schedule",
    summary="class-schedule: skyhook with the gain of the estimated road class on the linear and the nonlinear "
    "car (docs/active_preview.md)",
    run_table=_run_table,
)
