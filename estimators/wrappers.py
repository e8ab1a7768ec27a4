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
versions (:class:`RoadEstimateVectorObservation`, :class:`TrueRoadVectorObservation`) wrap the native vector
environments (next-step autoreset) and give the same values per sub-environment, also across autoresets.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import RecordConstructorArgs
from gymnasium.vector import VectorEnv, VectorWrapper

from .online import estimator_sensors, stepper

__all__ = [
    "ROAD_LIMIT_M",
    "RoadEstimateObservation",
    "RoadEstimateVectorObservation",
    "TrueRoadObservation",
    "TrueRoadVectorObservation",
    "default_road_estimator",
]

#: Bound of the appended road values in the observation space [m] (values are clipped there).
ROAD_LIMIT_M = 10.0
_MAX_LAG_S = 100.0


def default_road_estimator(sensors: Sequence[str], speed_kmh: float = 60.0, dt: float = 0.01) -> Any:
    """The shipped default estimator for the environment's ``sensors``, else a Kalman filter (with a warning).

    Tries :func:`estimators.default_estimator` for the channel sets the shipped defaults use, present among
    ``sensors`` (the speed-scheduled ones first when ``"speed"`` is observed, then ``heave_acc, roll_acc,
    pitch_acc``, then ``heave_acc, pitch_acc``), at the shortest shipped lag. Falls back to a fitted :class:`~estimators.kalman.KalmanRoadEstimator` for
    the environment's sensors at ``speed_kmh``.
    """
    sensors = tuple(sensors)
    candidates = [
        ("heave_acc", "roll_acc", "pitch_acc", "speed"),
        ("heave_acc", "pitch_acc", "speed"),
        ("heave_acc", "roll_acc", "pitch_acc"),
        ("heave_acc", "pitch_acc"),
    ]
    reason = "no shipped default matches the sensors"
    try:
        from . import deploy

        entries = deploy.default_entries()
        for cand in candidates:
            if not set(cand) <= set(sensors):
                continue
            lags = sorted(float(e["lag_s"]) for e in entries if tuple(e["sensors"]) == cand)
            for lag in lags:
                try:
                    return deploy.default_estimator(sensors=cand, lag_s=lag)
                except (ValueError, OSError) as exc:  # a shipped file that does not load
                    reason = repr(exc)
    except Exception as exc:  # the deploy module is being built by another package part
        reason = repr(exc)
    from .kalman import KalmanRoadEstimator

    chans = tuple(
        s
        for s in sensors
        if s in ("heave_acc", "pitch_acc", "roll_acc") or s.startswith(("body_acc_", "wheel_acc_", "susp_"))
    )
    if not chans:
        raise ValueError(
            f"no default road estimator for sensors {sensors}: include heave_acc and pitch_acc (or pass one)"
        )
    warnings.warn(
        f"no shipped default estimator for sensors {sensors} ({reason}); using a KalmanRoadEstimator on "
        f"{chans} at {speed_kmh:g} km/h",
        stacklevel=3,
    )
    return KalmanRoadEstimator(chans, speed_kmh=speed_kmh, dt=dt, lag_s=0.0).fit()


class _RoadFeatures:
    """History of one road signal per environment and the appended features (vectorised)."""

    def __init__(
        self,
        n_envs: int,
        dt: float,
        lag_steps: int,
        delay: int,
        preview_s: float | str | None,
        n_preview: int,
        wheelbase: float | None,
        min_speed: float,
    ) -> None:
        self.n, self.dt, self.lag_s = n_envs, dt, lag_steps * dt
        self.delay = int(delay)  # how far back r_newest sits in the pushed history (true road with a lag)
        if preview_s is None:
            self.n_preview, span_max = 0, 0.0
        else:
            if preview_s == "wheelbase":
                if not wheelbase:
                    raise ValueError(
                        "preview_s='wheelbase' needs a model with a wheelbase (half or full car)"
                    )
                span_max = wheelbase / min_speed
            else:
                span_max = float(preview_s)
                if not (math.isfinite(span_max) and span_max > 0):
                    raise ValueError(
                        f"preview_s must be None, 'wheelbase' or a time > 0 [s], got {preview_s!r}"
                    )
            if not isinstance(n_preview, (int, np.integer)) or n_preview < 2:
                raise ValueError(f"n_preview must be an integer >= 2, got {n_preview!r}")
            self.n_preview = int(n_preview)
        self.preview_s, self.wheelbase = preview_s, wheelbase
        self.H = self.delay + math.ceil(span_max / dt) + 2
        self._buf = np.zeros((n_envs, self.H))  # newest last
        self._frac = np.linspace(1.0, 0.0, max(self.n_preview, 1))  # fraction of the span back, oldest first
        self._span_steps = np.zeros(n_envs)
        self.size = 2 + self.n_preview
        if self.n_preview:
            self.set_speed(np.full(n_envs, min_speed), slice(None))

    def set_speed(self, speed: np.ndarray, mask: np.ndarray | slice) -> None:
        """Episode speeds [m/s] of the (masked) environments; fixes their interpolation points."""
        if not self.n_preview:
            return
        if self.preview_s == "wheelbase":
            self._span_steps[mask] = self.wheelbase / (np.asarray(speed, float)[mask] * self.dt)
        else:
            self._span_steps[mask] = float(self.preview_s) / self.dt  # type: ignore[arg-type]
        H = self.H
        pos = (H - 1 - self.delay) - self._span_steps[:, None] * self._frac[None, :]
        lo = np.clip(np.floor(pos).astype(np.int64), 0, H - 2)
        w = pos - lo
        base = np.arange(self.n)[:, None] * H
        self._i0, self._i1 = (base + lo).ravel(), (base + lo + 1).ravel()
        self._w0, self._w1 = (1.0 - w).ravel(), w.ravel()
        if self.n == 1:  # one env: the features are one small product with an interpolation matrix
            M = np.zeros((H, self.size))
            M[H - 1 - self.delay, 0] = 1.0
            np.add.at(M[:, 2:], (lo[0], np.arange(self.n_preview)), 1.0 - w[0])
            np.add.at(M[:, 2:], (lo[0] + 1, np.arange(self.n_preview)), w[0])
            self._M = M

    def reset(self, r0: np.ndarray, mask: np.ndarray | slice) -> None:
        self._buf[mask] = r0[mask, None]

    def push(self, r: np.ndarray) -> np.ndarray:
        b = self._buf
        b[:, :-1] = b[:, 1:]
        b[:, -1] = r
        return self.features()

    def features(self) -> np.ndarray:
        if self.n == 1 and self.n_preview:
            out = self._buf @ self._M
            out[:, 1] = self.lag_s
        else:
            out = self._features()
        np.minimum(out, ROAD_LIMIT_M, out=out)  # (np.clip is several times slower on small arrays)
        np.maximum(out, -ROAD_LIMIT_M, out=out)
        return out

    def _features(self) -> np.ndarray:
        out = np.empty((self.n, self.size))
        out[:, 0] = self._buf[:, self.H - 1 - self.delay]
        out[:, 1] = self.lag_s
        if self.n_preview:
            flat = self._buf.ravel()
            h = flat[self._i0] * self._w0
            h += flat[self._i1] * self._w1
            out[:, 2:] = h.reshape(self.n, self.n_preview)
        return out


def _env_settings(env: Any) -> tuple[tuple[str, ...], float, float | None, float, float]:
    """Sensors, dt, wheelbase, lowest and nominal speed [m/s] of a road_env environment (single or vector)."""
    base = env.unwrapped
    cfg = getattr(base, "config", None)
    if cfg is None:
        raise TypeError(f"{type(base).__name__} is not a road_env environment (no .config)")
    wheelbase = getattr(getattr(base, "plant", None), "model", None)
    wheelbase = getattr(wheelbase, "wheelbase", None)
    lo, hi = cfg.speed_range
    return tuple(cfg.sensors), float(cfg.dt), wheelbase, float(lo), 0.5 * (lo + hi)


def _extended_space(space: gym.spaces.Box, size: int) -> gym.spaces.Box:
    low = np.concatenate([space.low.astype(np.float32), np.full(size, -ROAD_LIMIT_M, np.float32)])
    high = np.concatenate([space.high.astype(np.float32), np.full(size, ROAD_LIMIT_M, np.float32)])
    low[space.shape[0] + 1], high[space.shape[0] + 1] = 0.0, _MAX_LAG_S
    return gym.spaces.Box(low, high, dtype=np.float32)


def _columns(env_sensors: tuple[str, ...], est: Any) -> np.ndarray:
    names = estimator_sensors(est)
    if names is None:
        raise ValueError(f"{type(est).__name__} does not name its sensors; cannot pick its input channels")
    missing = [s for s in names if s not in env_sensors]
    if missing:
        raise ValueError(
            f"the estimator reads {list(names)} but the environment observes {list(env_sensors)}; add "
            f"{missing} to the environment's sensors"
        )
    return np.asarray([env_sensors.index(s) for s in names])


# ------------------------------------------------------------------------------------------------ single env
class _RoadObservationBase(gym.ObservationWrapper, RecordConstructorArgs):
    _features: _RoadFeatures

    def _init_space(self) -> None:
        space = self.env.observation_space
        if not (isinstance(space, gym.spaces.Box) and len(space.shape) == 1):
            raise TypeError(f"the wrapped observation space must be a 1-D Box, got {space}")
        self._n_obs = space.shape[0]
        self.observation_space = _extended_space(space, self._features.size)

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
    estimator: a fitted estimator (anything :func:`estimators.online.stepper` accepts); default
        :func:`default_road_estimator` for the environment's sensors.
    preview_s: None (no history), ``"wheelbase"`` (wheelbase / speed of the episode) or a time [s].
    n_preview: history points (>= 2).
    """

    def __init__(
        self,
        env: gym.Env,
        estimator: Any = None,
        *,
        preview_s: float | str | None = None,
        n_preview: int = 8,
    ) -> None:
        RecordConstructorArgs.__init__(self, estimator=estimator, preview_s=preview_s, n_preview=n_preview)
        gym.ObservationWrapper.__init__(self, env)
        sensors, dt, wb, vmin, vnom = _env_settings(env)
        if estimator is None:
            estimator = default_road_estimator(sensors, speed_kmh=vnom * 3.6, dt=dt)
        self.estimator = estimator
        self._cols = _columns(sensors, estimator)
        self._stepper = stepper(estimator, 1, len(self._cols))
        self._features = _RoadFeatures(1, dt, self._stepper.lag_steps, 0, preview_s, n_preview, wb, vmin)
        self._init_space()

    def _clear(self) -> None:
        self._stepper.reset()

    def _road(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        r = self._stepper.step(np.asarray(obs, np.float64)[self._cols][None, :])
        return np.where(np.isfinite(r), r, 0.0)


class TrueRoadObservation(_RoadObservationBase):
    """Oracle: append the true front-left road ``lag_s`` ago from ``info["road"]``, same layout as
    :class:`RoadEstimateObservation` (``lag_s`` rounds to whole samples)."""

    def __init__(
        self,
        env: gym.Env,
        *,
        lag_s: float = 0.0,
        preview_s: float | str | None = None,
        n_preview: int = 8,
    ) -> None:
        RecordConstructorArgs.__init__(self, lag_s=lag_s, preview_s=preview_s, n_preview=n_preview)
        gym.ObservationWrapper.__init__(self, env)
        _, dt, wb, vmin, _ = _env_settings(env)
        if not (math.isfinite(lag_s) and lag_s >= 0):
            raise ValueError(f"lag_s must be >= 0 [s], got {lag_s!r}")
        L = round(lag_s / dt)
        self._features = _RoadFeatures(1, dt, L, L, preview_s, n_preview, wb, vmin)
        self._init_space()

    def _clear(self) -> None:
        pass

    def _road(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        return np.asarray(info["road"], np.float64).reshape(-1)[:1]


# ------------------------------------------------------------------------------------------------ vector env
class _RoadVectorBase(VectorWrapper):
    _features: _RoadFeatures

    def _init_space(self) -> None:
        env = self.env
        space = env.single_observation_space
        self._n_obs = space.shape[0]
        self.single_observation_space = _extended_space(space, self._features.size)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, env.num_envs)
        self._prev_done = np.zeros(env.num_envs, dtype=bool)

    def _road(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        raise NotImplementedError

    def _clear(self, mask: np.ndarray) -> None:
        raise NotImplementedError

    def _out(self, obs: np.ndarray, feats: np.ndarray) -> np.ndarray:
        out = np.empty((obs.shape[0], self._n_obs + feats.shape[1]), dtype=np.float32)
        out[:, : self._n_obs] = obs
        out[:, self._n_obs :] = feats
        return out

    def reset(self, *, seed: Any = None, options: dict[str, Any] | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        n = self.num_envs
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"], dtype=bool)
        self._start(obs, info, mask)
        self._prev_done[mask] = False
        return self._out(obs, self._last), info

    def _start(self, obs: np.ndarray, info: dict[str, Any], mask: np.ndarray) -> None:
        self._clear(mask)
        f = self._features
        f.set_speed(np.asarray(info["speed"], float), mask)
        r = self._road(obs, info, mask)
        f.reset(r, mask)
        old = f._buf[~mask].copy()
        feats = f.push(r)
        if not mask.all():  # the other sub-environments did not step: undo their push
            f._buf[~mask] = old
            self._last[mask] = feats[mask]
        else:
            self._last = feats

    def step(self, actions: Any):
        obs, reward, terminated, truncated, info = self.env.step(actions)
        f = self._features
        reset = self._prev_done
        if reset.any():  # next-step autoreset: these sub-environments return a new episode's first sample
            self._clear(reset)
            f.set_speed(np.asarray(info["speed"], float), reset)
        r = self._road(obs, info, None)
        if reset.any():
            f.reset(r, reset)
        self._last = f.push(r)
        self._prev_done = np.logical_or(terminated, truncated)
        return self._out(obs, self._last), reward, terminated, truncated, info


class RoadEstimateVectorObservation(_RoadVectorBase):
    """Batched :class:`RoadEstimateObservation` for the native vector environments (``gymnasium.make_vec``)."""

    def __init__(
        self,
        env: VectorEnv,
        estimator: Any = None,
        *,
        preview_s: float | str | None = None,
        n_preview: int = 8,
    ) -> None:
        super().__init__(env)
        sensors, dt, wb, vmin, vnom = _env_settings(env)
        if estimator is None:
            estimator = default_road_estimator(sensors, speed_kmh=vnom * 3.6, dt=dt)
        self.estimator = estimator
        self._cols = _columns(sensors, estimator)
        self._stepper = stepper(estimator, env.num_envs, len(self._cols))
        self._features = _RoadFeatures(
            env.num_envs, dt, self._stepper.lag_steps, 0, preview_s, n_preview, wb, vmin
        )
        self._last = np.zeros((env.num_envs, self._features.size))
        self._init_space()

    def _clear(self, mask: np.ndarray) -> None:
        self._stepper.reset(mask)

    def _road(self, obs: np.ndarray, info: dict[str, Any], mask: np.ndarray | None) -> np.ndarray:
        u = np.asarray(obs, np.float64)[:, self._cols]
        if mask is not None and not mask.all():  # partial reset: step only the reset sub-environments
            st = self._stepper
            if hasattr(st, "step_reset"):  # its state has a shared clock (FIR rings): a masked step
                r = st.step_reset(u, mask)
            else:
                saved = _stepper_state(st, ~mask)
                r = st.step(u)
                _restore_stepper_state(st, ~mask, saved)
        else:
            r = self._stepper.step(u)
        return np.where(np.isfinite(r), r, 0.0)


class TrueRoadVectorObservation(_RoadVectorBase):
    """Batched :class:`TrueRoadObservation` for the native vector environments."""

    def __init__(
        self,
        env: VectorEnv,
        *,
        lag_s: float = 0.0,
        preview_s: float | str | None = None,
        n_preview: int = 8,
    ) -> None:
        super().__init__(env)
        _, dt, wb, vmin, _ = _env_settings(env)
        L = round(lag_s / dt)
        self._features = _RoadFeatures(env.num_envs, dt, L, L, preview_s, n_preview, wb, vmin)
        self._last = np.zeros((env.num_envs, self._features.size))
        self._init_space()

    def _clear(self, mask: np.ndarray) -> None:
        pass

    def _road(self, obs: np.ndarray, info: dict[str, Any], mask: np.ndarray | None) -> np.ndarray:
        return np.asarray(info["road"], np.float64)[:, 0].copy()


def _stepper_state(st: Any, mask: np.ndarray) -> dict[str, Any]:
    """Copy of the per-environment state arrays of a stepper (rows ``mask``)."""
    return {
        k: v[mask].copy()
        for k, v in vars(st).items()
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == st.n_envs and k.startswith("_")
    }


def _restore_stepper_state(st: Any, mask: np.ndarray, saved: dict[str, Any]) -> None:
    for k, v in saved.items():
        getattr(st, k)[mask] = v
