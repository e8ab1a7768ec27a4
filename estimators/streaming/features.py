"""What the road observation wrappers append, computed once for both front doors (single and vector env).

:class:`RoadFeatures` keeps the history of one road signal per environment and returns the appended features
``[r_newest, lag_s, h_0, ..., h_{N-1}]`` (layout: :mod:`estimators.streaming.wrappers`); the helpers read a
road_env environment's settings and build the extended observation space.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from road_env.validation import InputTypeError

from .protocol import estimator_sensors

__all__ = [
    "MAX_LAG_S",
    "ROAD_LIMIT_M",
    "EnvSettings",
    "RoadFeatures",
    "check_fits_env",
    "env_settings",
    "estimator_columns",
    "extended_space",
]

#: Bound of the appended road values in the observation space [m] (values are clipped there).
ROAD_LIMIT_M = 10.0
#: Upper bound of the appended lag entry [s].
MAX_LAG_S = 100.0
#: Longest road history a preview may span [s].
MAX_PREVIEW_S = 60.0


class RoadFeatures:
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
                if not (math.isfinite(span_max) and 0 < span_max <= MAX_PREVIEW_S):
                    raise ValueError(
                        f"preview_s must be None, 'wheelbase' or a time in (0, {MAX_PREVIEW_S:g}] s, got {preview_s!r}"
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

    def push(self, r: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Append the newest road values ``r`` (n_envs,) — only to the ``mask`` environments if given — and
        return the features of every environment."""
        b = self._buf
        if mask is None or mask.all():
            b[:, :-1] = b[:, 1:]
            b[:, -1] = r
        else:
            b[mask, :-1] = b[mask, 1:]
            b[mask, -1] = r[mask]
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


@dataclass(frozen=True)
class EnvSettings:
    """What a road wrapper needs to know of a road_env environment."""

    sensors: tuple[str, ...]
    dt: float  # [s]
    wheelbase: float | None  # [m]; None for the quarter car
    v_min: float  # lowest episode speed [m/s]
    v_max: float  # highest episode speed [m/s]
    speed_kmh: tuple[float, float]  # the same range as configured [km/h] (compared with training conditions)

    @property
    def v_nominal(self) -> float:
        return 0.5 * (self.v_min + self.v_max)


def env_settings(env: Any) -> EnvSettings:
    """The :class:`EnvSettings` of a road_env environment (single or vector, possibly wrapped)."""
    base = env.unwrapped
    cfg = getattr(base, "config", None)
    if cfg is None:
        raise InputTypeError(f"{type(base).__name__} is not a road_env environment (no .config)")
    model = getattr(getattr(base, "plant", None), "model", None)
    wheelbase = getattr(model, "wheelbase", None) or None
    lo, hi = cfg.speed_range
    kmh = (float(cfg.speed_kmh[0]), float(cfg.speed_kmh[1]))
    return EnvSettings(tuple(cfg.sensors), float(cfg.dt), wheelbase, float(lo), float(hi), kmh)


def check_fits_env(est: Any, env: EnvSettings) -> None:
    """Refuse (``ValueError``) an estimator whose sample interval or training speed range does not match the
    environment's (it would silently estimate wrongly: a dt 0.01 s filter on a 0.02 s env loses 0.18 in R)."""
    name = type(est).__name__
    est_dt = getattr(est, "dt", None)
    if est_dt is not None and abs(float(est_dt) - env.dt) > 1e-9 * env.dt:
        raise ValueError(
            f"the {name} samples at dt={float(est_dt):g} s but the environment steps at dt={env.dt:g} s; "
            f"use an estimator trained at dt={env.dt:g} s (road-env train-estimator) or make the env with "
            f"dt={float(est_dt):g}"
        )
    cond = getattr(est, "training_conditions_", None) or {}
    if "speeds_kmh" in cond:
        lo, hi = (float(v) for v in cond["speeds_kmh"])
        v_lo, v_hi = env.speed_kmh
        if v_lo < lo - 1e-6 or v_hi > hi + 1e-6:
            raise ValueError(
                f"the environment drives at {v_lo:g}–{v_hi:g} km/h but the {name} was trained on {lo:g}–{hi:g} "
                "km/h; train one for these speeds (road-env train-estimator --speeds LO,HI) or narrow speed_kmh"
            )


def extended_space(space: gym.spaces.Box, size: int) -> gym.spaces.Box:
    low = np.concatenate([space.low.astype(np.float32), np.full(size, -ROAD_LIMIT_M, np.float32)])
    high = np.concatenate([space.high.astype(np.float32), np.full(size, ROAD_LIMIT_M, np.float32)])
    low[space.shape[0] + 1], high[space.shape[0] + 1] = 0.0, MAX_LAG_S
    return gym.spaces.Box(low, high, dtype=np.float32)


def estimator_columns(env_sensors: tuple[str, ...], est: Any) -> np.ndarray:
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
