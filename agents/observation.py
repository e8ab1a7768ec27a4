"""The observation the agents of every task read: the task sensors, their fixed scales, and wrappers.

:data:`SENSORS` — heave / roll / pitch acceleration (IMU), body vertical velocity at each corner (integrated
corner accelerometers), suspension velocity at each corner (differentiated travel sensors) and suspension
deflection at each corner (the travel sensors). :data:`SCALES` divide them (about their RMS on class C at
60 km/h, passive car); appended road values [m] are divided by :data:`ROAD_SCALE`.

:class:`ScaleObservation` divides an observation by fixed per-channel factors; :class:`RewardStateObservation`
appends the state of the env's reward hook (the Wk filter state of the tasks' comfort reward), so that the
reward stays a function of what the agent sees.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from road_env.vehicle import FULL_CORNERS

__all__ = ["ROAD_SCALE", "SCALES", "SENSORS", "RewardStateObservation", "ScaleObservation", "appended_scales"]

SENSORS: tuple[str, ...] = (
    "heave_acc",
    "roll_acc",
    "pitch_acc",
    *tuple(f"body_vel_{c}" for c in FULL_CORNERS),
    *tuple(f"susp_vel_{c}" for c in FULL_CORNERS),
    *tuple(f"susp_defl_{c}" for c in FULL_CORNERS),
)
#: Divisors of the sensor channels (about their RMS on class C at 60 km/h, passive car).
SCALES = np.array([1.0, 1.5, 1.0] + [0.1] * 4 + [0.15] * 4 + [0.006] * 4, dtype=np.float32)
#: Divisor of the appended road values [m].
ROAD_SCALE = 0.02


class ScaleObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Divide the observation by fixed per-channel factors (declared space scaled alike)."""

    def __init__(self, env: gym.Env, scales: np.ndarray) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, scales=scales)
        gym.ObservationWrapper.__init__(self, env)
        self.scales = np.asarray(scales, dtype=np.float32)
        sp = env.observation_space
        self.observation_space = gym.spaces.Box(sp.low / self.scales, sp.high / self.scales, dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return (observation / self.scales).astype(np.float32)


class RewardStateObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Append ``env.unwrapped.reward_hook.state`` (a 1-D array of fixed length, order one) to the observation."""

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ObservationWrapper.__init__(self, env)
        hook = env.unwrapped.reward_hook
        if hook is None or not hasattr(hook, "state"):
            raise ValueError("RewardStateObservation needs an env whose reward_hook has a state")
        self._hook = hook
        n = len(hook.state)
        sp = env.observation_space
        self.observation_space = gym.spaces.Box(
            np.concatenate([sp.low, np.full(n, -np.inf)]).astype(np.float32),
            np.concatenate([sp.high, np.full(n, np.inf)]).astype(np.float32),
            dtype=np.float32,
        )

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.concatenate([observation, self._hook.state]).astype(np.float32)


def appended_scales(env: gym.Env, scales: np.ndarray) -> np.ndarray:
    """``scales`` padded with ones to the length of ``env``'s observation (appended states keep their values)."""
    n = env.observation_space.shape[0] - len(scales)
    return np.concatenate([np.asarray(scales, np.float32), np.ones(n, np.float32)])
