"""Deployable active skyhook without preview.

:class:`ActiveSkyhook`: ``f = −c_sky · v_body`` per corner from the corner body-velocity sensors (integrated
corner accelerometers, :data:`agents.observation.SENSORS`), clipped to the actuator limit; no road, no state —
what a production active suspension without preview can do.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["ActiveSkyhook"]

#: Column of the first corner body velocity in the task sensors (heave, roll, pitch first).
_BODY_VEL = slice(3, 7)


@dataclass
class ActiveSkyhook:
    """Active skyhook on the corner body velocities; ``c_sky`` [N·s/m], ``max_force_n`` [N]."""

    env: Any
    c_sky: float = 3000.0
    max_force_n: float = 2500.0

    def reset(self) -> None:
        pass

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        v = np.asarray(info.get("raw_obs", obs), float)[_BODY_VEL]
        f = np.clip(-self.c_sky * v, -self.max_force_n, self.max_force_n)
        return (f / self.env.unwrapped.plant.max_force).astype(np.float32)
