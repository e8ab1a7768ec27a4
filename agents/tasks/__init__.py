"""The tasks, one folder each, and their registry :data:`TASKS` (name → :class:`~agents.tasks.spec.Task`).

* ``semi-active`` (:mod:`agents.tasks.semi_active`): semi-active dampers, the classical controllers, the LQR
  oracle, the SB3 agents' table; Gymnasium id ``road_env/SemiActive-v0``;
* ``active-preview`` (:mod:`agents.tasks.active_preview`): four lagged force actuators with a wheelbase preview
  of the road estimate, the LQ / LQG references, the residual agents on the LQG; id ``road_env/ActivePreview-v0``;
* ``class-schedule`` (:mod:`agents.tasks.class_schedule`): skyhook with the gain of the estimated road class.

The CLI (``road-env train-agent``, ``road-env evaluate-agents``) and the trainers loop over :data:`TASKS`.
"""

from __future__ import annotations

from .active_preview import TASK as ACTIVE_PREVIEW
from .class_schedule import TASK as CLASS_SCHEDULE
from .semi_active import TASK as SEMI_ACTIVE
from .spec import Task, TrainingHooks

__all__ = ["TASKS", "Task", "TrainingHooks", "get_task", "trainable_tasks"]

TASKS: dict[str, Task] = {t.name: t for t in (SEMI_ACTIVE, ACTIVE_PREVIEW, CLASS_SCHEDULE)}


def get_task(name: str) -> Task:
    """The task ``name`` of :data:`TASKS` (``ValueError`` listing them otherwise)."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; valid tasks: {tuple(TASKS)}")
    return TASKS[name]


def trainable_tasks() -> tuple[str, ...]:
    """Names of the tasks ``train-agent`` can train."""
    return tuple(n for n, t in TASKS.items() if t.trainable)
