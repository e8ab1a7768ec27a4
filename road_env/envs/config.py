"""Validated, frozen settings of a road_env environment (:class:`EnvConfig`) and the constants they refer to.

Every environment keyword (``docs/extending.md``) lands in one frozen dataclass. Construction normalises and checks every
field and raises ``ValueError`` naming the offending value and the valid choices;
:meth:`EnvConfig.from_kwargs` additionally rejects unknown keys, listing the valid ones. The single and the
vector environments build their plant from the same :class:`EnvConfig`, so they cannot disagree about a
setting.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from numbers import Real
from typing import Any

import numpy as np

from road_env.envs.registration import DEFAULT_DT, DEFAULT_DURATION_S
from road_env.road import ISO_CLASSES, RoadProfile, as_road_profile, gd_n0
from road_env.validation import (
    PARAMETER_CONSTRAINTS,
    SPEED_RANGE_KMH,
    check_param,
    kmh_to_m_s,
    real_number,
)
from road_env.vehicle import (
    DEFAULT_SENSORS,
    MODEL_NAMES,
    NONLINEAR,
    FullCarParams,
    HalfCarParams,
    NonlinearFullCarParams,
    NonlinearHalfCarParams,
    NonlinearQuarterCarParams,
    QuarterCarParams,
    available_channels,
    sensor_channels,
)

__all__ = [
    "ACTIVE_MAX_FORCE",
    "CONTROL_MODES",
    "DEFAULT_REWARD_WEIGHTS",
    "DEFAULT_SENSORS",
    "MAX_ACTUATOR_LAG_S",
    "MAX_SPEED_KMH",
    "RENDER_MODES",
    "REWARD_TERMS",
    "SEMI_ACTIVE_DAMPING",
    "SEMI_ACTIVE_SUBSTEP",
    "TRAVEL_REF",
    "EnvConfig",
    "dampers_per_corner",
    "valid_sensors",
]

#: Control modes: paper dampers only; one damping rate per corner; one actuator force per corner.
CONTROL_MODES: tuple[str, ...] = ("passive", "semi_active", "active")
#: Render modes (``"human"`` needs pygame: ``pip install road-env[render]``).
RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")
#: Semi-active damping range of one damper [N·s/m]; action −1 → 500, +1 → 6000, linear in between.
SEMI_ACTIVE_DAMPING: tuple[float, float] = (500.0, 6000.0)
#: Largest semi-active sub-step [s]: a step dt is split into ceil(dt / 0.0025) sub-steps (4 at dt = 0.01 s).
SEMI_ACTIVE_SUBSTEP: float = 0.0025
#: Largest force of one active actuator [N]; action ±1 → ±3000 N.
ACTIVE_MAX_FORCE: float = 3000.0
#: Longest accepted actuator lag time constant [s].
MAX_ACTUATOR_LAG_S: float = PARAMETER_CONSTRAINTS["actuator_lag_s"].high
#: Highest accepted speed [km/h] (a road car; it also bounds the ``speed`` channel's observation range).
MAX_SPEED_KMH: float = SPEED_RANGE_KMH[1]
#: Suspension-travel reference of the reward [m] (a typical rattle space).
TRAVEL_REF: float = 0.1
#: Reward terms per model (see the environments' ``## Rewards`` section).
REWARD_TERMS: dict[str, tuple[str, ...]] = {
    "full": ("heave_acc", "pitch_acc", "roll_acc", "tire_load", "susp_travel"),
    "half": ("heave_acc", "pitch_acc", "tire_load", "susp_travel"),
    "quarter": ("heave_acc", "tire_load", "susp_travel"),
}

#: Default reward weights. Comfort: heave acceleration, and pitch / roll acceleration weighted by the squared
#: ISO 2631-1 rotational multiplying factors for a seated person (pitch 0.40 m/rad, roll 0.63 m/rad); road
#: holding: (dynamic / static tire load)² ×10 (a 10 % RMS load variation costs like 0.32 m/s² RMS heave);
#: travel: (deflection / 0.1 m)², negligible unless the suspension approaches its rattle space.
DEFAULT_REWARD_WEIGHTS: dict[str, float] = {
    "heave_acc": 1.0,
    "pitch_acc": 0.40**2,
    "roll_acc": 0.63**2,
    "tire_load": 10.0,
    "susp_travel": 1.0,
}

_PARAMS = {"full": FullCarParams, "half": HalfCarParams, "quarter": QuarterCarParams}
_NONLINEAR = {
    "full": NonlinearFullCarParams,
    "half": NonlinearHalfCarParams,
    "quarter": NonlinearQuarterCarParams,
}


def dampers_per_corner(model: str) -> int:
    """Physical dampers (and actuators) behind one model corner: the half car lumps an axle's two into one."""
    return 2 if model == "half" else 1


def valid_sensors(model: str) -> tuple[str, ...]:
    """Sensor channel names of ``model``: the vehicle channels plus ``"speed"`` [m/s]."""
    return ("speed", *available_channels(model))


def _speed_range(value: Any) -> tuple[float, float]:
    """``speed_kmh`` (one speed or a ``(low, high)`` range [km/h]) as a checked ``(low, high)`` pair."""
    if isinstance(value, np.ndarray):  # a NumPy scalar or pair reads as the Python one
        value = value.item() if value.size == 1 else tuple(value.tolist())
    if isinstance(value, (str, bytes)) or not isinstance(value, (Real, Sequence)) or isinstance(value, bool):
        raise ValueError(f"speed_kmh must be a speed or a (low, high) range [km/h], got {value!r}")
    pair = (value, value) if isinstance(value, Real) else tuple(value)
    if len(pair) != 2:
        raise ValueError(f"speed_kmh range must be (low, high) [km/h], got {value!r} ({len(pair)} values)")
    low, high = (check_param("speed_kmh", v) for v in pair)
    if low > high:
        raise ValueError(f"speed_kmh range is inverted: low = {low!r} > high = {high!r} [km/h]")
    return low, high


def _road_classes(value: Any) -> tuple[str, ...]:
    classes = (value,) if isinstance(value, str) else value
    if not isinstance(classes, Sequence) or isinstance(classes, bytes) or len(classes) == 0:
        raise ValueError(f"road_class must be a class or a non-empty tuple of classes from {ISO_CLASSES}, "
                         f"got {value!r}")  # fmt: skip
    for c in classes:
        gd_n0(c)  # raises naming the class and listing the valid ones
    return tuple(classes)


def _vehicle(model: str, value: Any) -> Any:
    """The vehicle setting: None, a linear or nonlinear parameter set of the model (half and quarter car: or of
    the full car, reduced later), a dict of the linear fields, or ``"nonlinear"`` (the model's default
    nonlinear car, returned as its parameter set)."""
    if value is None:
        return None
    if isinstance(value, str):
        if value != NONLINEAR:
            raise ValueError(f"vehicle must be a parameter set, a dict of its fields, None or {NONLINEAR!r}, "
                             f"got {value!r}")  # fmt: skip
        return _NONLINEAR[model]()
    if isinstance(value, Mapping):
        return _PARAMS[model].from_dict(value)
    ok: tuple[type, ...] = (FullCarParams, NonlinearFullCarParams)
    if model != "full":
        ok = (_PARAMS[model], _NONLINEAR[model], *ok)
    if not isinstance(value, ok):
        names = " or ".join(t.__name__ for t in ok)
        raise ValueError(f"vehicle for the {model} car must be {names} (or a dict of its fields, or "
                         f"{NONLINEAR!r}), got {type(value).__name__}")  # fmt: skip
    return value


def _reward_weights(model: str, value: Any) -> tuple[tuple[str, float], ...]:
    """The weight of each reward term of ``model`` (missing terms keep :data:`DEFAULT_REWARD_WEIGHTS`)."""
    terms = REWARD_TERMS[model]
    given = dict(value or {})
    unknown = sorted(set(given) - set(terms))
    if unknown:
        raise ValueError(f"unknown reward term(s) {unknown} for the {model} car; valid terms: {list(terms)}")
    weights = tuple(
        (t, real_number(f"reward_weights[{t!r}]", given.get(t, DEFAULT_REWARD_WEIGHTS[t]), "1"))
        for t in terms
    )
    if not all(math.isfinite(w) and w >= 0 for _, w in weights):
        raise ValueError(f"reward weights must be finite and >= 0, got {dict(weights)}")
    return weights


@dataclass(frozen=True)
class EnvConfig:
    """Settings of one environment (see the environments' ``## Arguments``); SI units except ``speed_kmh``.

    Ranges come from :data:`road_env.validation.PARAMETER_CONSTRAINTS` (shared with the CLI).

    Attributes
    ----------
    model: ``"full"`` (7-DOF), ``"half"`` (pitch plane) or ``"quarter"``.
    road_class: ISO 8608 classes; one is drawn uniformly per episode (a single class is a 1-tuple).
    speed_kmh: ``(low, high)`` [km/h], 1 <= low <= high <= 250; drawn uniformly per episode (fixed if equal).
        :attr:`speed_range` is the same in m/s, the unit everything behind the config uses.
    dt: time step [s] in [1e-4, 0.1]. duration_s: episode length [s] in (0, 3600]; an episode has
        round(duration_s/dt) steps.
    sensors: observed channels in order (``None`` → the model's :data:`DEFAULT_SENSORS`).
    sensor_noise: white Gaussian noise std as a fraction in [0, 1] of each clean channel's stationary RMS.
    control: one of :data:`CONTROL_MODES`.
    vehicle: parameter set (``None`` → the paper's car); half/quarter also accept a :class:`FullCarParams`.
        A nonlinear parameter set, or ``"nonlinear"`` for the model's default one, selects the nonlinear car
        (:mod:`road_env.envs.nonlinear_plant`); it is stored as that parameter set.
    reward_weights: weight per reward term (missing terms keep :data:`DEFAULT_REWARD_WEIGHTS`).
    render_mode: ``None`` or one of :data:`RENDER_MODES`.
    actuator_lag_s: time constant τ [s] of a first-order lag between the commanded and the acting force of
        each active actuator (``τ ḟ = F_max·a − f``, integrated exactly; 0 = no lag, the force acts at once).
        Only with ``control="active"`` on the linear car; the state then ends with the acting forces ``f``
        [N] per corner (``info["state"] = [z; ż; f]``), zero at reset. Range [0, 1] s.
    road_profile: ``None`` (random ISO 8608 roads) or a measured profile to drive every episode on: a
        :class:`~road_env.road.RoadProfile` or the path of a distance/elevation file
        (:meth:`~road_env.road.RoadProfile.from_file`); ``road_class`` is then not used.
    """

    model: str = "full"
    road_class: str | tuple[str, ...] = ("B",)
    speed_kmh: float | tuple[float, float] = (60.0, 60.0)
    dt: float = DEFAULT_DT
    duration_s: float = DEFAULT_DURATION_S
    sensors: tuple[str, ...] | None = None
    sensor_noise: float = 0.0
    control: str = "passive"
    vehicle: (
        FullCarParams
        | HalfCarParams
        | QuarterCarParams
        | NonlinearFullCarParams
        | NonlinearHalfCarParams
        | NonlinearQuarterCarParams
        | Mapping[str, float]
        | str
        | None
    ) = None
    reward_weights: Mapping[str, float] | tuple[tuple[str, float], ...] | None = None
    render_mode: str | None = None
    road_profile: RoadProfile | str | os.PathLike[str] | None = None
    actuator_lag_s: float = 0.0

    #: ``speed_kmh`` in m/s ``(low, high)``, set once from it (not a keyword).
    speed_range: tuple[float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.model not in MODEL_NAMES:
            raise ValueError(f"unknown model {self.model!r}; valid models: {MODEL_NAMES}")
        set_ = object.__setattr__
        set_(self, "road_class", _road_classes(self.road_class))
        set_(self, "speed_kmh", _speed_range(self.speed_kmh))
        set_(self, "speed_range", tuple(kmh_to_m_s(v) for v in self.speed_kmh))  # type: ignore[union-attr]
        self._check_timing()
        set_(self, "sensors", sensor_channels(self.model, self.sensors))
        set_(self, "sensor_noise", check_param("sensor_noise", self.sensor_noise))
        if self.control not in CONTROL_MODES:
            raise ValueError(f"unknown control mode {self.control!r}; valid modes: {CONTROL_MODES}")
        set_(self, "vehicle", _vehicle(self.model, self.vehicle))
        self._check_actuator_lag()
        set_(self, "reward_weights", _reward_weights(self.model, self.reward_weights))
        set_(self, "road_profile", as_road_profile(self.road_profile))
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {self.render_mode!r}; valid modes: None, {RENDER_MODES}")

    def _check_timing(self) -> None:
        """``dt`` and ``duration_s`` in their ranges, the episode at least one step long."""
        object.__setattr__(self, "dt", check_param("dt", self.dt))
        object.__setattr__(self, "duration_s", check_param("duration_s", self.duration_s))
        if round(self.duration_s / self.dt) < 1:
            raise ValueError(
                f"duration_s = {self.duration_s!r} s is shorter than one step dt = {self.dt!r} s"
            )

    def _check_actuator_lag(self) -> None:
        """``actuator_lag_s`` in its range, and only on the linear car's active control."""
        lag = check_param("actuator_lag_s", self.actuator_lag_s)
        if lag > 0 and self.control != "active":
            raise ValueError(
                f"actuator_lag_s = {lag!r} s needs control='active' (force actuators), got control={self.control!r}"
            )
        if lag > 0 and isinstance(self.vehicle, (NonlinearFullCarParams, NonlinearHalfCarParams,
                                                 NonlinearQuarterCarParams)):  # fmt: skip
            raise ValueError(f"actuator_lag_s = {lag!r} s is available on the linear car only (vehicle=None)")
        object.__setattr__(self, "actuator_lag_s", lag)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The valid keyword names."""
        return tuple(f.name for f in fields(cls) if f.init)

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Build from environment keywords; unknown keys raise ``ValueError`` listing the valid ones."""
        unknown = sorted(set(kwargs) - set(cls.keys()))
        if unknown:
            raise ValueError(f"unknown environment keyword(s) {unknown}; valid keywords: {list(cls.keys())}")
        return cls(**kwargs)

    @property
    def n_steps(self) -> int:
        """Steps per episode, ``round(duration_s / dt)`` (the registered ``max_episode_steps``: defaults)."""
        return round(self.duration_s / self.dt)

    @property
    def weights(self) -> dict[str, float]:
        """Reward weight per term."""
        return dict(self.reward_weights)  # type: ignore[arg-type]
