"""The active-suspension task environment: four force actuators with a first-order lag, realistic sensors, and a
two-track wheelbase preview of the front road (estimated or true).

:func:`make_active_env` builds ``road_env/FullCar-v0`` with ``control="active"`` (±:data:`MAX_FORCE_N` used of
the env's ±3 kN), ``actuator_lag_s`` = :data:`ACTUATOR_LAG_S`, the sensors :data:`agents.observation.SENSORS` (IMU,
corner body velocities, suspension velocities and travel), and appends the preview
(:mod:`estimators.streaming.preview`):

* ``road="none"``: nothing (the preview LQ then only knows the road now);
* ``road="estimated"``: :class:`~estimators.streaming.RoadEstimateObservation` (``preview="wheelbase"``) with the
  shipped heave+roll+pitch estimator of lag ``estimator_lag_s``. The estimators were trained on the passive car,
  whose accelerations the actuators change; :class:`ForceCompensation` therefore first removes the actuators'
  own response from the sensor channels (the linear car's response to the known commands, from the plant's exact
  step with zero road), so the estimator sees the passive car's signals;
* ``road="true"``: :class:`~estimators.streaming.TrueRoadObservation` with the same layout (oracle), optionally
  delayed by ``estimator_lag_s``.

:class:`PreviewError` and :class:`ShuffledPreview` alter the buffer for the ablation rows (injected coloured
estimate error; the buffer of a random earlier time).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import road_env  # noqa: F401  (registers the ids)
from estimators.defaults import select_default
from estimators.streaming import RoadEstimateObservation, TrueRoadObservation
from road_env.road import synthesize_elevations

from ...observation import SENSORS

__all__ = [
    "ACTUATOR_LAG_S",
    "ESTIMATOR_SENSORS",
    "MAX_FORCE_N",
    "ROADS",
    "ForceCompensation",
    "PreviewError",
    "ShuffledPreview",
    "make_active_env",
]

#: Actuator time constant [s] of the task (a fast hydraulic / electromagnetic actuator: 20–30 ms).
ACTUATOR_LAG_S = 0.025
#: Actuator limit used by the controllers [N] (the env's action ±1 is ±3 kN).
MAX_FORCE_N = 2500.0
#: The estimator's inputs: both tracks need roll (``estimators.streaming.preview``).
ESTIMATOR_SENSORS = ("heave_acc", "roll_acc", "pitch_acc")
ROADS = ("none", "estimated", "true")
N_POINTS = 16


class ForceCompensation(gym.Wrapper):
    """Subtract the actuators' own response from the observed sensor channels (module docstring).

    A parallel copy of the plant with zero road, driven by the clipped commands the env received: its outputs
    are exactly what the forces add to each channel of the linear car, so ``obs − y_force`` is the passive car's
    response to the road. The uncompensated observation stays in ``info["raw_obs"]`` for the controllers.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        p = env.unwrapped.plant
        self._p = p
        self._x = np.zeros(p.n_x)

    def reset(self, **kwargs: Any):
        self._x[:] = 0.0
        return self.env.reset(**kwargs)

    def step(self, action: Any):
        p = self._p
        u = p.max_force * np.clip(np.asarray(action, float), -1.0, 1.0)
        z = p.Mx @ self._x + p.Mf @ u
        self._x = z[: p.n_x]
        obs, reward, term, trunc, info = self.env.step(action)
        y = z[p.n_x : p.n_x + p.n_obs]
        info["raw_obs"] = obs  # what the sensors read (the controllers' input)
        return (obs - y).astype(np.float32), reward, term, trunc, info


class PreviewError(gym.ObservationWrapper):
    """Add a coloured error of ``rms_m`` [m] RMS to the preview buffer: an ISO 8608 (w = 2) road of its own per
    track and episode, fixed in space (the buffer's points read it at their distances)."""

    def __init__(self, env: gym.Env, rms_m: float, seed: int = 0) -> None:
        super().__init__(env)
        self.rms_m = float(rms_m)
        self._rng = np.random.default_rng(seed)
        self._n_base = len(env.unwrapped.plant.sensors)

    def reset(self, **kwargs: Any):
        base = self.env.unwrapped
        cfg = base.config
        self._dx = 0.05
        length = cfg.speed_range[1] * cfg.duration_s + 2 * base.plant.model.wheelbase + 5.0
        e = synthesize_elevations(1e-6, int(length / self._dx), self._dx, self._rng, n_tracks=2)[0]
        e -= e.mean(axis=1, keepdims=True)
        self._err = e * (self.rms_m / e.std(axis=1, keepdims=True))
        self._t = 0
        return super().reset(**kwargs)

    def step(self, action: Any):
        self._t += 1
        return super().step(action)

    def observation(self, obs: np.ndarray) -> np.ndarray:
        base = self.env.unwrapped
        nb = self._n_base
        n = (obs.shape[0] - nb - 2) // 2
        lag, v = float(obs[nb + 2 * n]), float(obs[nb + 2 * n + 1])
        L = base.plant.model.wheelbase
        s_front = v * base.plant.dt * self._t + L + 2.0  # offset: points behind the start stay on the record
        d = v * lag + L * (n - 1 - np.arange(n)) / (n - 1)
        grid = np.arange(self._err.shape[1]) * self._dx
        out = obs.copy()
        for track in range(2):
            out[nb + track * n : nb + (track + 1) * n] += np.interp(s_front - d, grid, self._err[track])
        return out


class ShuffledPreview(gym.ObservationWrapper):
    """Replace the preview buffer by the buffer of a uniformly random earlier step, at least ``min_back_s`` [s]
    ago (the values keep their statistics, the timing is lost)."""

    def __init__(self, env: gym.Env, min_back_s: float = 1.0, seed: int = 0) -> None:
        super().__init__(env)
        self._rng = np.random.default_rng(seed)
        self._min = max(1, round(min_back_s / env.unwrapped.plant.dt))
        self._nb = len(env.unwrapped.plant.sensors)
        self._hist: list[np.ndarray] = []

    def reset(self, **kwargs: Any):
        self._hist = []
        return super().reset(**kwargs)

    def observation(self, obs: np.ndarray) -> np.ndarray:
        nb = self._nb
        n2 = obs.shape[0] - nb - 2
        self._hist.append(obs[nb : nb + n2].copy())
        k = len(self._hist) - 1
        j = int(self._rng.integers(0, k - self._min + 1)) if k >= self._min else 0
        out = obs.copy()
        out[nb : nb + n2] = self._hist[j]
        return out


def make_active_env(
    road: str = "none",
    *,
    road_class: Any = "B",
    speed_kmh: Any = 60.0,
    duration_s: float = 30.0,
    estimator_lag_s: float = 0.0,
    actuator_lag_s: float = ACTUATOR_LAG_S,
    **env_kwargs: Any,
) -> gym.Env:
    """The active task env (module docstring); ``road`` in :data:`ROADS`."""
    if road not in ROADS:
        raise ValueError(f"road must be one of {ROADS}, got {road!r}")
    env = gym.make(
        "road_env/FullCar-v0",
        control="active",
        actuator_lag_s=actuator_lag_s,
        sensors=SENSORS,
        road_class=road_class,
        speed_kmh=speed_kmh,
        duration_s=duration_s,
        **env_kwargs,
    )
    if road == "estimated":
        # the linear filter, the one kind shipped at every lag of the table (0 / 0.07 / 0.13 s), so the lag rows
        # compare one estimator family; the policies were trained on it
        est = select_default(
            ESTIMATOR_SENSORS, lag=float(estimator_lag_s), speed_scheduled=False, kind="wiener"
        )
        return RoadEstimateObservation(ForceCompensation(env), est, preview="wheelbase", n_preview=N_POINTS)
    if road == "true":
        return TrueRoadObservation(env, lag_s=estimator_lag_s, preview="wheelbase", n_preview=N_POINTS)
    return env
