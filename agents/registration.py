"""Registration of the task ids (``road_env/SemiActive-v0``, ``road_env/ActivePreview-v0``) with Gymnasium.

Loaded on ``import road_env`` through the ``road_env.envs`` entry-point group (``pyproject.toml``), so it must
import nothing heavy: the ids point at their env factories by string and Gymnasium imports them on
``gymnasium.make``.
"""

from __future__ import annotations

import gymnasium as gym

__all__ = ["TASK_IDS", "register_envs"]

#: Registered task id → entry point of its env factory (``agents/tasks/<task>/``).
TASK_IDS: dict[str, str] = {
    "road_env/SemiActive-v0": "agents.tasks.semi_active.env:make_env",
    "road_env/ActivePreview-v0": "agents.tasks.active_preview.agent_env:make_env",
}


def register_envs() -> None:
    """Register every id in :data:`TASK_IDS` (idempotent)."""
    for env_id, entry in TASK_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry)
