"""Two-track wheelbase preview: the road of both front wheels over the wheelbase, sampled in space.

With ``preview="wheelbase"`` the road observation wrappers (:mod:`estimators.streaming.wrappers` and
:mod:`estimators.streaming.vector_wrappers`) append, after the environment's own observation (float32)::

    [..., l_0, ..., l_{N-1}, r_0, ..., r_{N-1}, lag_s, speed]

* ``l_j`` / ``r_j`` — the left / right track's road [m] at the distance
  ``d_j = v·lag_s + wheelbase·(N − 1 − j)/(N − 1)`` behind the front axle (oldest first: ``l_0`` lies a wheelbase
  behind the newest value ``l_{N-1}``). For :class:`~estimators.streaming.wrappers.RoadEstimateObservation` the
  values are the estimator's outputs (the road ``lag_s`` ago is its newest one), for
  :class:`~estimators.streaming.wrappers.TrueRoadObservation` the true road under the front wheels
  (``info["road"][:2]``). With a lag-0 source the buffer is exactly the road the rear axle is about to meet
  (``l_0`` is under the rear-left wheel now); a source with lag ``λ`` leaves ``L/v − λ`` of preview.
  The points are fixed in space, so the layout does not change with speed; between samples the values are
  interpolated linearly in time; before an episode's first sample the history holds the first value.
* ``lag_s`` — the source's lag [s]; ``speed`` — the episode's speed [m/s].

**The right track.** The shipped estimators estimate the front-left road. The car is left–right symmetric, so the
same estimator fed the *mirrored* sensors (left and right corners swapped, roll channels negated) estimates the
front-right road (:func:`mirror_columns`). With heave, roll and pitch the two estimates differ by what roll
observes; with only heave and pitch (2 sensors) the mirrored input equals the original, so both tracks read the
same estimate — the part of the road common to both tracks (heave/pitch preview, no roll preview).

:class:`TrackPairFeatures` keeps the histories: one :class:`~estimators.streaming.features.RoadFeatures` with two
rows per environment (its ``"wheelbase"`` span ``L/v`` is exactly the spatial sampling above).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .features import MAX_LAG_S, ROAD_LIMIT_M, RoadFeatures

__all__ = ["PREVIEW_MODES", "TrackPairFeatures", "mirror_columns", "preview_space"]

#: Values of the wrappers' ``preview`` keyword.
PREVIEW_MODES: tuple[str, ...] = ("wheelbase",)
_SWAP = {"LF": "RF", "RF": "LF", "LR": "RR", "RR": "LR"}


def check_preview(preview: str | None, preview_s: object, wheelbase: float | None, full_car: bool) -> None:
    """``ValueError`` unless ``preview`` is None or one of :data:`PREVIEW_MODES` usable on this environment."""
    if preview is None:
        return
    if preview not in PREVIEW_MODES:
        raise ValueError(f"preview must be None or one of {PREVIEW_MODES}, got {preview!r}")
    if preview_s is not None:
        raise ValueError(f"give preview={preview!r} or preview_s={preview_s!r}, not both")
    if not (wheelbase and full_car):
        raise ValueError("preview='wheelbase' needs the full car (two tracks and a wheelbase)")


def preview_space(space: gym.spaces.Box, n_points: int, max_speed: float) -> gym.spaces.Box:
    """``space`` extended by the preview layout (module docstring); ``max_speed`` [m/s] bounds the speed entry."""
    n = 2 * n_points
    low = np.concatenate([space.low, np.full(n, -ROAD_LIMIT_M), [0.0, 0.0]]).astype(np.float32)
    high = np.concatenate([space.high, np.full(n, ROAD_LIMIT_M), [MAX_LAG_S, max_speed]]).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def mirror_channel(name: str) -> tuple[str, float]:
    """The channel that reads, on the mirrored car, what ``name`` reads on the car, and its sign."""
    if name.startswith("roll_"):
        return name, -1.0
    base, _, corner = name.rpartition("_")
    if corner in _SWAP:
        return f"{base}_{_SWAP[corner]}", 1.0
    return name, 1.0


def mirror_columns(env_sensors: tuple[str, ...], names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Columns of the environment observation and signs that give the estimator's inputs ``names`` for the
    mirrored car (module docstring); ``ValueError`` if a mirrored channel is not observed."""
    cols, signs = [], []
    for n in names:
        m, s = mirror_channel(n)
        if m not in env_sensors:
            raise ValueError(f"the right-track estimate needs {m!r} (mirror of {n!r}); add it to the sensors")
        cols.append(env_sensors.index(m))
        signs.append(s)
    return np.asarray(cols), np.asarray(signs)


class TrackPairFeatures:
    """Histories of the left and right road of ``n_envs`` environments and the appended preview features.

    The interface of :class:`~estimators.streaming.features.RoadFeatures` with road values of shape
    ``(n_envs, 2)`` (left, right) and features of shape ``(n_envs, size)``, ``size = 2·n_points + 2``.
    """

    def __init__(
        self,
        n_envs: int,
        dt: float,
        lag_steps: int,
        delay: int,
        n_points: int,
        wheelbase: float,
        min_speed: float,
    ) -> None:
        self.n = n_envs
        self._rows = RoadFeatures(
            2 * n_envs, dt, lag_steps, delay, "wheelbase", n_points, wheelbase, min_speed
        )
        self.lag_s = self._rows.lag_s
        self.n_points = self._rows.n_preview
        self.size = 2 * self.n_points + 2
        self._speed = np.zeros(n_envs)

    @staticmethod
    def _pair(mask: np.ndarray | slice) -> np.ndarray | slice:
        return mask if isinstance(mask, slice) else np.repeat(np.asarray(mask, bool), 2)

    def set_speed(self, speed: np.ndarray, mask: np.ndarray | slice) -> None:
        """Episode speeds [m/s] (n_envs,) of the (masked) environments."""
        speed = np.asarray(speed, float)
        self._speed[mask] = speed[mask]
        self._rows.set_speed(np.repeat(speed, 2), self._pair(mask))

    def reset(self, r0: np.ndarray, mask: np.ndarray | slice) -> None:
        self._rows.reset(np.asarray(r0, float).reshape(-1), self._pair(mask))

    def push(self, r: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Append the newest (left, right) values ``r`` (n_envs, 2) and return every environment's features."""
        pm = None if mask is None else self._pair(mask)
        rows = self._rows.push(np.asarray(r, float).reshape(-1), pm)  # type: ignore[arg-type]
        out = np.empty((self.n, self.size))
        h = rows[:, 2:].reshape(self.n, 2 * self.n_points)
        out[:, : 2 * self.n_points] = h
        out[:, -2] = self.lag_s
        out[:, -1] = self._speed
        return out
