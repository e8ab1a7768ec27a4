"""Where the road class matters: a semi-active skyhook whose gain follows the *estimated* ISO 8608 class.

On the linear car a clipped damper on an ISO (w = 2) road is positively homogeneous: scaling the road scales every
trajectory, so the best skyhook gain is the same on every class and knowing the class is worth nothing (measured:
the comfort-optimal ``c_sky`` of the grid is 3000 N·s/m on classes B, C, D and E alike). The nonlinear car breaks
this (progressive springs, jounce bumpers 22 mm from static, digressive dampers, tire lift-off): on rough roads
the suspension reaches its bumpers and more sky damping pays. This module measures what a controller gains when it
is told the class by the road estimate.

Pieces:

* :class:`DamperCompensation` — the shipped estimators were trained on the passive car; a semi-active damper
  changes the accelerations they read (fed the raw sensors of a skyhook car the band road variance read 10–300×
  too high). The wrapper removes the response of the car's *linear core* to the damper's deviation from passive:
  per step the deviation force ``f = −(κ − 1)·F(v̄)`` (``κ = c_cmd / c_passive`` scales the damper curve ``F``;
  ``F(v) = c_passive·v`` on the linear car; ``v̄`` the step's mean suspension velocity from the measured travel,
  so ``f`` delivers the damper's impulse) drives a zero-road copy of the core, and its outputs are subtracted.
  On the linear car this is superposition, up to the plant's sub-step distribution of the force within a step
  (residual 4–5 % of each channel's RMS under random commands; raw: 25–33 %); on the nonlinear car the core's
  response is an approximation (15–20 %; raw 32–40 %). Tested in ``tests/agents/test_class_schedule.py``.
* :class:`RunningRoughness` — the online Gd(n0): the exponential mean, over :data:`WINDOW_M` of road, of the
  squared lag-0 band estimate, divided by the band variance of a unit Gd(n0) (the ISO PSD through the causal
  30 m reference band, :func:`band_variance_per_gd`).
* :class:`WheelRoughness` — a second estimate that needs no model of the controlled car: below wheel hop the
  wheel follows the road whatever the damper does, so the front-left wheel's displacement (the integral of
  ``body_vel_LF − susp_vel_LF``, both task sensors) through the same causal 30 m band, squared into a
  :class:`RunningRoughness`, reads the band road's variance. Measured (30 s, seeds 1000–1002, 60 km/h): 0.76–1.33
  of the nominal class Gd(n0) passive or under skyhook, on both cars, against 0.69–0.95 for the true band road
  (a 500 m stretch of an ISO road varies about its class); the lag-0 acceleration estimate reads 1.3–3.3 on
  the linear car (its error variance adds to the road's) and 56–260 under skyhook on the nonlinear car, where the
  linear-core compensation leaves 40 % of the accelerations (raw: 70 %).
* :class:`ScheduledSkyhook` — skyhook with the gain of the class from ``source``: ``"fixed"`` (one gain for every
  class), ``"true"`` (the episode's class, an oracle), ``"estimated"`` (the running class of the appended road
  estimate) or ``"wheel"`` (the running class of :class:`WheelRoughness`); the fixed gain until
  :data:`WARMUP_M` of road is seen.

The table (:func:`class_schedule_table`, ``road-env evaluate-agents --task class-schedule``) tunes the gains on
training seeds and scores held-out seeds on both cars.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import scipy.signal

from estimators.band import REFERENCE_CUTOFF_M, highpass_sos, reference_power_gain
from road_env.road.iso8608 import DEFAULT_BAND, N0, classify, gd_n0

from ..semi_active.controllers import SkyhookController

__all__ = [
    "GAIN_GRID",
    "SCHEDULE_CLASSES",
    "WARMUP_M",
    "WINDOW_M",
    "DamperCompensation",
    "RunningRoughness",
    "ScheduledSkyhook",
    "WheelRoughness",
    "band_variance_per_gd",
]

#: Skyhook gains of the grid [N·s/m].
GAIN_GRID: tuple[float, ...] = (1000.0, 2000.0, 3000.0, 4500.0, 6000.0, 10000.0, 20000.0)
#: Classes the schedule distinguishes (a running class outside them takes the nearest).
SCHEDULE_CLASSES: tuple[str, ...] = ("B", "C", "D", "E")
#: Averaging length of the running roughness [m] (the band's variance sits near its 30 m cutoff).
WINDOW_M = 150.0
#: Road length before the estimated class is used [m].
WARMUP_M = 50.0
_CORNERS = ("LF", "RF", "LR", "RR")


def band_variance_per_gd(cutoff_wavelength_m: float | None = None) -> float:
    """Variance [m²] of an ISO 8608 (w = 2) road of Gd(n0) = 1 m³ through the causal reference band (the band the
    estimators estimate), over the synthesis band :data:`~road_env.road.iso8608.DEFAULT_BAND`."""
    cut = REFERENCE_CUTOFF_M if cutoff_wavelength_m is None else cutoff_wavelength_m
    n = np.geomspace(*DEFAULT_BAND, 20001)
    g = N0**2 * n**-2.0 * reference_power_gain(n, cut, passes=1)
    return float(np.trapezoid(g, n))


class DamperCompensation(gym.Wrapper):
    """Remove the semi-active damper's own response from the observed sensors (module docstring).

    Needs the ``susp_vel_*`` and ``susp_defl_*`` sensors of all four corners. The uncompensated observation is
    kept in ``info["raw_obs"]``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        p = env.unwrapped.plant
        if p.control != "semi_active":
            raise ValueError(f"DamperCompensation needs a semi-active env, got control={p.control!r}")
        s = list(p.sensors)
        need = [f"susp_{k}_{c}" for k in ("vel", "defl") for c in _CORNERS]
        missing = [n for n in need if n not in s]
        if missing:
            raise ValueError(f"DamperCompensation needs the sensors {need}; missing {missing}")
        self._p = p
        self._iv = [s.index(f"susp_vel_{c}") for c in _CORNERS]
        self._id = [s.index(f"susp_defl_{c}") for c in _CORNERS]
        self._C = p.C[: p.n_obs]
        self._Df = p.Df[: p.n_obs]
        self._forces = None if p.nonlinear is None else p.nonlinear.stepper.forces
        self._x = np.zeros(p.n_x)
        self._d = np.zeros(len(_CORNERS))

    def _deviation(self, action: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The damper force beyond passive at suspension velocities ``v`` (4, k), in the plant's force
        convention (one column per velocity)."""
        p = self._p
        if self._forces is None:
            return -p.delta_damping(action)[:, None] * v
        kappa = np.broadcast_to((p.damping(action) / p.c_passive)[:, None], v.shape)
        F = self._forces
        return F.damper(v, kappa)[0] - F.damper(v, np.ones_like(kappa))[0]

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self._x[:] = 0.0
        self._d = np.asarray(obs, float)[self._id]
        info["raw_obs"] = obs
        return obs, info

    def step(self, action: Any):
        p = self._p
        a = np.clip(np.asarray(action, float), -1.0, 1.0)
        obs, reward, term, trunc, info = self.env.step(action)
        o = np.asarray(obs, float)
        d = o[self._id]
        # column 0: the step's mean velocity from the measured travel (the impulse of the step); column 1: the
        # velocity now (the accelerations carry the force at the sample)
        f = self._deviation(a, np.stack([(d - self._d) / p.dt, o[self._iv]], axis=1))
        self._d = d
        self._x = p.dss.Ad @ self._x + p.dss.Bfd @ f[:, 0]
        y = self._C @ self._x + self._Df @ f[:, 1]
        info["raw_obs"] = obs
        return (o - y).astype(np.float32), reward, term, trunc, info


@dataclass
class RunningRoughness:
    """Online Gd(n0) [m³] from a lag-0 band road estimate (module docstring)."""

    window_m: float = WINDOW_M
    unit: float = field(default_factory=band_variance_per_gd)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.distance_m = 0.0
        self._m2 = 0.0
        self._w = 0.0

    def update(self, r_m: float, ds_m: float) -> float:
        """Add the estimate ``r_m`` [m] after ``ds_m`` [m] of road; returns the running Gd(n0) [m³]."""
        a = float(np.exp(-ds_m / self.window_m))
        self._m2 = a * self._m2 + (1 - a) * r_m * r_m
        self._w = a * self._w + (1 - a)  # bias correction of the young mean
        self.distance_m += ds_m
        return self.gd_n0

    @property
    def gd_n0(self) -> float:
        return self._m2 / self._w / self.unit if self._w > 0 else float("nan")


@dataclass
class WheelRoughness:
    """Online Gd(n0) [m³] from the front-left wheel's motion (module docstring); ``update`` takes the wheel's
    vertical velocity [m/s], the road advanced [m] and the speed [m/s]."""

    window_m: float = WINDOW_M

    def __post_init__(self) -> None:
        self.rough = RunningRoughness(self.window_m)
        self.reset()

    def reset(self) -> None:
        self.rough.reset()
        self._z = 0.0
        self._sos: np.ndarray | None = None
        self._zi: np.ndarray | None = None

    @property
    def distance_m(self) -> float:
        return self.rough.distance_m

    def update(self, wheel_vel: float, ds_m: float, speed: float) -> float:
        if ds_m <= 0.0:
            return self.rough.gd_n0
        if self._sos is None:  # constant speed over an episode: one design
            self._sos = highpass_sos(ds_m)
            self._zi = np.zeros((self._sos.shape[0], 2))
        self._z += wheel_vel * ds_m / speed
        y, self._zi = scipy.signal.sosfilt(self._sos, [self._z], zi=self._zi)
        return self.rough.update(float(y[0]), ds_m)


def _nearest_class(gd: float, classes: tuple[str, ...]) -> str:
    c = classify(max(gd, 1e-12))
    if c in classes:
        return c
    logs = {k: abs(np.log(gd_n0(k) / max(gd, 1e-12))) for k in classes}
    return min(logs, key=logs.__getitem__)


@dataclass
class ScheduledSkyhook:
    """Skyhook with the gain of the class from ``source`` (module docstring). ``gains``: class → c_sky
    [N·s/m]; ``fixed_gain``: the one gain of ``source="fixed"`` (and of the schedules' warm-up).
    ``source="estimated"``: the env appends a lag-0 road estimate at observation index ``road_index``
    (:class:`~estimators.streaming.RoadEstimateObservation`); ``source="wheel"``: ``wheel_index`` =
    (index of ``body_vel_LF``, index of ``susp_vel_LF``) in the observation."""

    gains: dict[str, float]
    fixed_gain: float
    source: str = "estimated"
    road_index: int | None = None
    wheel_index: tuple[int, int] | None = None
    window_m: float = WINDOW_M
    classes_seen: list[str] = field(default_factory=list)

    SOURCES = ("fixed", "true", "estimated", "wheel")

    def __post_init__(self) -> None:
        if self.source not in self.SOURCES:
            raise ValueError(f"source must be one of {self.SOURCES}, got {self.source!r}")
        if self.source == "estimated" and self.road_index is None:
            raise ValueError("source='estimated' needs road_index (where the road estimate is appended)")
        if self.source == "wheel" and self.wheel_index is None:
            raise ValueError("source='wheel' needs wheel_index (the body_vel_LF and susp_vel_LF indices)")
        self._classes = tuple(sorted(self.gains))
        self._rough: RunningRoughness | WheelRoughness = (
            WheelRoughness(self.window_m) if self.source == "wheel" else RunningRoughness(self.window_m)
        )
        self._ctrl = {c: SkyhookController(c_sky=g) for c, g in self.gains.items()}
        self._fixed = SkyhookController(c_sky=self.fixed_gain)
        self.reset()

    def reset(self) -> None:
        self._rough.reset()
        self._s_m: float | None = None
        self.classes_seen = []

    def current_class(self, obs: Any, info: dict[str, Any]) -> str | None:
        """The class the gain is taken from now (None: the fixed gain)."""
        if self.source == "fixed":
            return None
        if self.source == "true":
            return _nearest_class(gd_n0(info["road_class"]), self._classes)
        s = float(info["distance"])
        ds = 0.0 if self._s_m is None else s - self._s_m
        self._s_m = s
        if isinstance(self._rough, WheelRoughness):
            ib, iv = self.wheel_index  # type: ignore[misc]
            gd = self._rough.update(float(obs[ib]) - float(obs[iv]), ds, float(info["speed"]))
        else:
            gd = self._rough.update(float(obs[self.road_index]), ds)
        if self._rough.distance_m < WARMUP_M:
            return None
        return _nearest_class(gd, self._classes)

    def act(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        c = self.current_class(obs, info)
        self.classes_seen.append(c or "-")
        return (self._fixed if c is None else self._ctrl[c]).act(obs, info)
