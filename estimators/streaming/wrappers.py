"""Observation wrappers that append road information to a road_env observation.

Layout appended after the environment's own observation (float32)::

    [..., r_newest, lag_s, h_0, ..., h_{N-1}]

* ``r_newest`` — the newest front-left road value [m]: for :class:`RoadEstimateObservation` the estimator's
  newest estimate (of the road ``lag_s`` ago; samples the estimator cannot yet produce read 0), for
  :class:`TrueRoadObservation` the true front-left road ``lag_s`` ago (``info["road"][0]``, oracle);
* ``lag_s`` — that lag [s] (constant; lets one policy read estimators of different lags);
* with ``preview_s`` set: ``N = n_preview`` samples of the history of ``r`` over the last ``span`` seconds
  (oldest first, ``h_{N-1} = r_newest``; linear interpolation between samples), ``span = preview_s`` or, with
  ``preview_s="wheelbase"``, ``wheelbase / speed`` of the episode — the stretch of road the front wheel crossed
  that the rear axle is about to meet. Before the episode's first sample the history holds the first value.

The estimator reads its sensor channels (``estimator.sensors``) from the environment's observation, so those
channels must be among the environment's ``sensors``. Its state is cleared on every reset. The batched
versions (:mod:`estimators.streaming.vector_wrappers`) wrap the native vector environments (next-step autoreset)
and give the same values per sub-environment, also across autoresets.

With ``preview="wheelbase"`` (full car) the appended layout is instead the two-track spatial preview of
:mod:`estimators.streaming.preview`: ``[..., l_0 … l_{N-1}, r_0 … r_{N-1}, lag_s, speed]``.
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import RecordConstructorArgs

from road_env.validation import InputTypeError, lag_steps

from .features import (
    EnvSettings,
    RoadFeatures,
    check_fits_env,
    env_settings,
    estimator_columns,
    extended_space,
)
from .preview import TrackPairFeatures, check_preview, mirror_columns, preview_space
from .protocol import estimator_sensors, stepper

__all__ = ["RoadEstimateObservation", "TrueRoadObservation", "default_road_estimator"]

#: Channels the Kalman fallback may read (body and wheel motion; not speed).
_KALMAN_CHANNELS = ("heave_acc", "pitch_acc", "roll_acc")
_KALMAN_PREFIXES = ("body_acc_", "wheel_acc_", "susp_")


def default_road_estimator(env: EnvSettings) -> Any:
    """The shipped estimator :func:`estimators.defaults.select_default` picks for the environment's sensors
    (shortest lag), if it fits the environment's dt and speed range; else, with a warning saying why, a Kalman
    filter on the environment's body channels at its nominal speed and dt."""
    from estimators.defaults import select_default
    from estimators.models.kalman import KalmanRoadEstimator

    try:
        est = select_default(env.sensors, lag="shortest")
        check_fits_env(est, env)
        return est
    except (ValueError, OSError) as exc:  # no shipped set fits, a shipped file does not load, or not this env
        reason = str(exc)
    chans = tuple(s for s in env.sensors if s in _KALMAN_CHANNELS or s.startswith(_KALMAN_PREFIXES))
    if not chans:
        raise ValueError(
            f"no default road estimator for sensors {env.sensors}: include heave_acc and pitch_acc (or pass one)"
        )
    speed_kmh = 0.5 * (env.speed_kmh[0] + env.speed_kmh[1])
    warnings.warn(
        f"no shipped default estimator fits this environment ({reason}); using a KalmanRoadEstimator on "
        f"{chans} at {speed_kmh:g} km/h",
        stacklevel=3,
    )
    return KalmanRoadEstimator(chans, speed_kmh=speed_kmh, dt=env.dt, lag_s=0.0).fit()


def estimator_for_env(estimator: Any, env: EnvSettings) -> Any:
    """``estimator`` checked against the environment (:func:`check_fits_env`), or the default one."""
    if estimator is None:
        return default_road_estimator(env)
    check_fits_env(estimator, env)
    return estimator


def road_features(
    n_envs: int,
    st: EnvSettings,
    n_lag: int,
    delay: int,
    preview: str | None,
    preview_s: Any,
    n_points: int,
    full_car: bool,
) -> RoadFeatures | TrackPairFeatures:
    """The features object of a road wrapper: one track (``preview=None``) or the two-track preview."""
    check_preview(preview, preview_s, st.wheelbase, full_car)
    if preview is None:
        return RoadFeatures(n_envs, st.dt, n_lag, delay, preview_s, n_points, st.wheelbase, st.v_min)
    return TrackPairFeatures(n_envs, st.dt, n_lag, delay, n_points, st.wheelbase, st.v_min)  # type: ignore[arg-type]


def wrapped_space(
    space: gym.spaces.Box, features: RoadFeatures | TrackPairFeatures, st: EnvSettings
) -> gym.spaces.Box:
    """The observation space of a road wrapper around ``space``."""
    if isinstance(features, TrackPairFeatures):
        return preview_space(space, features.n_points, st.v_max)
    return extended_space(space, features.size)


def is_full_car(env: Any) -> bool:
    return getattr(getattr(env.unwrapped, "config", None), "model", None) == "full"


class _RoadObservationBase(gym.ObservationWrapper, RecordConstructorArgs):
    _features: RoadFeatures | TrackPairFeatures

    def _init_space(self) -> None:
        space = self.env.observation_space
        if not (isinstance(space, gym.spaces.Box) and len(space.shape) == 1):
            raise InputTypeError(f"the wrapped observation space must be a 1-D Box, got {space}")
        self._n_obs = space.shape[0]
        self.observation_space = wrapped_space(space, self._features, env_settings(self.env))

    def _road(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        raise NotImplementedError

    def _clear(self) -> None:
        raise NotImplementedError

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._clear()
        f = self._features
        one = np.ones(1, dtype=bool)
        f.set_speed(np.asarray([info["speed"]], float), one)
        r = self._road(obs, info)
        f.reset(r, one)
        self._last = f.push(r)
        return self.observation(obs), info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._last = self._features.push(self._road(obs, info))
        return self.observation(obs), reward, terminated, truncated, info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        out = np.empty(self._n_obs + self._features.size, dtype=np.float32)
        out[: self._n_obs] = observation
        out[self._n_obs :] = self._last[0]
        return out


class RoadEstimateObservation(_RoadObservationBase):
    """Append the estimated front-left road (see the module docstring for the layout).

    Parameters
    ----------
    env: a road_env environment (possibly wrapped) whose ``sensors`` include the estimator's channels.
    estimator: a fitted estimator (anything :func:`estimators.streaming.stepper` accepts); default
        :func:`default_road_estimator` for the environment's sensors.
    preview_s: None (no history), ``"wheelbase"`` (wheelbase / speed of the episode) or a time [s].
    n_preview: history points (>= 2); with ``preview="wheelbase"`` the points per track (16 if not given).
    preview: None or ``"wheelbase"``: the two-track spatial preview (:mod:`estimators.streaming.preview`;
        the right track from the mirrored sensors; full car only; excludes ``preview_s``).
    """

    def __init__(
        self,
        env: gym.Env,
        estimator: Any = None,
        *,
        preview_s: float | str | None = None,
        n_preview: int | None = None,
        preview: str | None = None,
    ) -> None:
        RecordConstructorArgs.__init__(
            self, estimator=estimator, preview_s=preview_s, n_preview=n_preview, preview=preview
        )
        gym.ObservationWrapper.__init__(self, env)
        st = env_settings(env)
        n_points = n_preview if n_preview is not None else (8 if preview is None else 16)
        check_preview(preview, preview_s, st.wheelbase, is_full_car(env))
        self.estimator = estimator = estimator_for_env(estimator, st)
        self._cols, self._sign = estimator_input(st.sensors, estimator, preview)
        self._stepper = stepper(estimator, self._cols.shape[0], self._cols.shape[1])
        self._features = road_features(
            1, st, self._stepper.lag_steps, 0, preview, preview_s, n_points, is_full_car(env)
        )
        self._init_space()

    def _clear(self) -> None:
        self._stepper.reset()

    def _road(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        u = np.asarray(obs, np.float64)[self._cols] * self._sign  # (1 or 2 tracks, n_sensors)
        r = np.where(np.isfinite(r := self._stepper.step(u)), r, 0.0)
        return r if r.size == 1 else r.reshape(1, 2)


class TrueRoadObservation(_RoadObservationBase):
    """Oracle: append the true front-left road ``lag_s`` ago from ``info["road"]``, same layout as
    :class:`RoadEstimateObservation` (``lag_s`` a whole number of steps, :func:`road_env.validation.lag_steps`); with ``preview="wheelbase"`` both
    front wheels' roads in the two-track preview layout."""

    def __init__(
        self,
        env: gym.Env,
        *,
        lag_s: float = 0.0,
        preview_s: float | str | None = None,
        n_preview: int | None = None,
        preview: str | None = None,
    ) -> None:
        RecordConstructorArgs.__init__(
            self, lag_s=lag_s, preview_s=preview_s, n_preview=n_preview, preview=preview
        )
        gym.ObservationWrapper.__init__(self, env)
        st = env_settings(env)
        L = lag_steps(lag_s, st.dt)
        n_points = n_preview if n_preview is not None else (8 if preview is None else 16)
        self._n_tracks = 1 if preview is None else 2
        self._features = road_features(1, st, L, L, preview, preview_s, n_points, is_full_car(env))
        self._init_space()

    def _clear(self) -> None:
        pass

    def _road(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        r = np.asarray(info["road"], np.float64).reshape(-1)[: self._n_tracks]
        return r if self._n_tracks == 1 else r.reshape(1, 2)


def estimator_input(
    env_sensors: tuple[str, ...], estimator: Any, preview: str | None
) -> tuple[np.ndarray, np.ndarray]:
    """Observation columns ``(n_tracks, n_inputs)`` and signs feeding the estimator: the left track, and with
    a two-track ``preview`` also the mirrored car (:func:`~estimators.streaming.preview.mirror_columns`)."""
    cols = estimator_columns(env_sensors, estimator)
    if preview is None:
        return cols[None, :], np.ones((1, cols.size))
    mcols, msign = mirror_columns(env_sensors, tuple(estimator_sensors(estimator) or ()))
    return np.stack([cols, mcols]), np.stack([np.ones(cols.size), msign])
