"""The streaming (step-by-step) form of a road estimator, vectorised over environments.

``predict`` works on whole records; an observation wrapper needs one estimate per step. Every registered
estimator returns its streaming form from ``est.stepper(n_envs)``; :func:`stepper` also accepts foreign
estimators that only have ``predict``. The protocol::

    st = stepper(est, n_envs)          # est.stepper(n_envs) where the estimator has one
    st.reset(mask=None)                # clear the state of all (or the masked) environments
    r = st.step(u_k)                   # u_k: (n_envs, n_sensors) newest samples -> (n_envs,) newest estimate

``step`` returns the estimate of the front-left road ``lag_steps`` samples before ``u_k``: for a record ``u``
fed sample by sample, the value returned at sample ``k`` equals ``est.predict(u)[k - L]``.

Start of a record: the recursive estimators (Kalman, ARX, NARX) start exactly like ``predict`` (zero state,
respectively NaN until their input taps exist, then the feedback initial value). The FIR estimator
(:class:`~estimators.models.wiener.WienerEstimator`, whose window is ~12 s) treats the time before the first
sample as zero input — the car at rest, which is how every environment episode starts (static equilibrium) — so
it is defined from the first step; it equals ``predict`` on the record preceded by ``W − 1`` zeros.
"""

from __future__ import annotations

import warnings
from typing import Any, Protocol

import numpy as np

from road_env.validation import InputTypeError, lag_steps

__all__ = [
    "EstimatorStepper",
    "SlidingWindowStepper",
    "check_step_input",
    "estimator_lag_steps",
    "estimator_sensors",
    "mask_index",
    "stepper",
]


class EstimatorStepper(Protocol):
    """Streaming estimator state for ``n_envs`` environments."""

    n_envs: int
    n_sensors: int
    lag_steps: int

    def reset(self, mask: np.ndarray | None = None) -> None: ...

    def step(self, u_k: np.ndarray) -> np.ndarray: ...


def mask_index(mask: np.ndarray | None, n: int) -> np.ndarray | slice:
    """Index of the environments ``mask`` selects (all of them for ``None``)."""
    if mask is None:
        return slice(None)
    m = np.asarray(mask, dtype=bool)
    if m.shape != (n,):
        raise ValueError(f"mask must be a bool array of shape ({n},), got shape {m.shape}")
    return m


def check_step_input(u_k: Any, n: int, m: int) -> np.ndarray:
    """``u_k`` as float64 ``(n_envs, n_sensors) = (n, m)``, else ``ValueError`` naming the shape."""
    u = np.asarray(u_k, dtype=np.float64)
    if u.shape != (n, m):
        raise ValueError(f"u_k must have shape (n_envs, n_sensors) = ({n}, {m}), got {u.shape}")
    return u


def estimator_sensors(est: Any) -> tuple[str, ...] | None:
    """The channel names an estimator reads (None when it does not name them)."""
    s = getattr(est, "sensors", None)
    return None if s is None else tuple(s)


def estimator_lag_steps(est: Any) -> int:
    """Lag in samples: ``lag_steps_`` of a fitted estimator, else its ``lag_s`` [s] in samples of its ``dt``
    [s] by :func:`road_env.validation.lag_steps` (no lag attribute: 0; a nonzero lag needs a ``dt``)."""
    if hasattr(est, "lag_steps_"):
        return int(est.lag_steps_)
    return lag_steps(getattr(est, "lag_s", 0.0) or 0.0, getattr(est, "dt", None))


class SlidingWindowStepper:
    """Any estimator with ``predict``: keeps the newest ``window`` samples and re-runs ``predict`` on them
    every step (zero input before the first sample). Slow — O(window) per step and env — so it warns."""

    def __init__(self, est: Any, n_envs: int, n_sensors: int, window: int = 400) -> None:
        warnings.warn(
            f"{type(est).__name__} has no streaming form; RoadEstimate steps re-run predict over a "
            f"{window}-sample window each step (slow)",
            stacklevel=3,
        )
        self.est = est
        self.n_envs, self.n_sensors = int(n_envs), int(n_sensors)
        self.lag_steps = estimator_lag_steps(est)
        self.window = max(int(window), self.lag_steps + 2)
        self._buf = np.zeros((self.n_envs, self.window, self.n_sensors))

    def reset(self, mask: np.ndarray | None = None) -> None:
        self._buf[mask_index(mask, self.n_envs)] = 0.0

    def step(self, u_k: np.ndarray) -> np.ndarray:
        u = check_step_input(u_k, self.n_envs, self.n_sensors)
        self._buf[:, :-1] = self._buf[:, 1:]
        self._buf[:, -1] = u
        out = np.empty(self.n_envs)
        for i in range(self.n_envs):
            out[i] = np.asarray(self.est.predict(self._buf[i]))[self.window - 1 - self.lag_steps]
        return out


def stepper(est: Any, n_envs: int = 1, n_sensors: int | None = None) -> EstimatorStepper:
    """The streaming form of ``est`` for ``n_envs`` environments: ``est.stepper(n_envs)``, or for a foreign
    estimator with only ``predict`` a :class:`SlidingWindowStepper` (``n_sensors`` needed if it does not name
    its sensors)."""
    own = getattr(est, "stepper", None)
    if callable(own):
        return own(n_envs)
    name = type(est).__name__
    if not hasattr(est, "predict"):
        raise InputTypeError(f"{name} has no predict(); cannot build a streaming estimator from it")
    if n_sensors is None:
        sensors = estimator_sensors(est)
        if sensors is None:
            raise ValueError(f"{name} does not name its sensors: pass n_sensors")
        n_sensors = len(sensors)
    return SlidingWindowStepper(est, n_envs, n_sensors)
