"""The active task's Gymnasium id and training conditions (no imports: read by the task spec and the env)."""

from __future__ import annotations

from typing import Any

__all__ = ["ACTIVE_TRAIN_ENV", "ENV_ID"]

#: Gymnasium id of the task (:func:`agents.tasks.active_preview.agent_env.make_env`).
ENV_ID = "road_env/ActivePreview-v0"
#: Training conditions (class B and C, 60 km/h, 10 s episodes).
ACTIVE_TRAIN_ENV: dict[str, Any] = {"road_class": ("B", "C"), "speed_kmh": 60.0, "duration_s": 10.0}
