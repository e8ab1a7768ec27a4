"""Argument checks shared by every road_env module: one wording for every bad-number error, one range per parameter.

Each check returns the value as a float or raises ``ValueError`` naming the argument, its unit, the valid range
and the value it got, e.g. ``dt must be finite and > 0 [s], got 0``.

:data:`PARAMETER_CONSTRAINTS` is the one table of the environment and simulation parameters' valid ranges
(as scikit-learn's ``_parameter_constraints``): :class:`~road_env.envs.config.EnvConfig`,
:func:`~road_env.simulate.simulate`, the reset options and the ``road-env`` argument types
(:func:`road_env.cli_types.param_type`) all read it, so the library and the command line accept the same
values. The unit conversions at the boundary are :func:`kmh_to_m_s` (a user's km/h to the SI m/s used inside)
and :func:`lag_steps` (an estimation lag [s] to whole samples of ``dt``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from numbers import Real
from typing import Any, ClassVar, TypeVar

import numpy as np


class InputTypeError(TypeError, ValueError):
    """An argument of the wrong type: a ``TypeError`` for Python callers, and bad input (like every
    ``ValueError`` of these checks) for the ``road-env`` command, which reports it in one line. Any other
    ``TypeError`` is a defect, reported by the command as an internal error."""


def real_number(name: str, value: Any, unit: str) -> float:
    """``value`` as a float; bools and non-numbers raise ``ValueError`` naming ``name`` and ``unit``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number [{unit}], got {value!r}")
    return float(value)


def positive(name: str, value: Any, unit: str) -> float:
    """``value`` as a float if it is finite and > 0."""
    v = real_number(name, value, unit)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} must be finite and > 0 [{unit}], got {value!r}")
    return v


def non_negative(name: str, value: Any, unit: str) -> float:
    """``value`` as a float if it is finite and >= 0."""
    v = real_number(name, value, unit)
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0 [{unit}], got {value!r}")
    return v


#: Physical ranges of the simulation (errors name them): below 1 km/h the band's longest road wave takes minutes
#: to pass and the road synthesis needs gigabytes; above 250 km/h no car is calibrated.
SPEED_RANGE_KMH: tuple[float, float] = (1.0, 250.0)
#: Step [s]: below 0.1 ms nothing new is resolved (wheel hop is ~12 Hz); above 0.1 s the wheel is not.
DT_RANGE_S: tuple[float, float] = (1e-4, 0.1)
#: Longest record or episode [s].
MAX_DURATION_S: float = 3600.0
#: Largest working memory one call may plan [bytes] (an estimate is checked before allocating).
MAX_PLANNED_BYTES: float = 8 * 2**30


@dataclasses.dataclass(frozen=True)
class Interval:
    """A closed (or half-open) range of a real parameter, with its unit; ``str()`` is how errors write it."""

    low: float
    high: float
    unit: str
    low_open: bool = False

    def __str__(self) -> str:
        high = "inf)" if math.isinf(self.high) else f"{self.high:g}]"
        return f"{'(' if self.low_open else '['}{self.low:g}, {high} {self.unit}"

    def contains(self, v: float) -> bool:
        """Whether the float ``v`` is finite and in the range."""
        above = v > self.low if self.low_open else v >= self.low
        return math.isfinite(v) and above and v <= self.high

    def check(self, name: str, value: Any) -> float:
        """``value`` as a float if it is a real number in the range; else ``ValueError`` naming ``name``, the
        range with its unit and the value."""
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.integer, np.floating)):
            raise ValueError(f"{name} must be a real number in {self}, got {value!r}")
        v = float(value)
        if not self.contains(v):
            raise ValueError(f"{name} must be in {self}, got {value!r}")
        return v


#: The valid range of each environment / simulation parameter, in its user-facing unit (the one place that states
#: it; :class:`~road_env.envs.config.EnvConfig`, :func:`~road_env.simulate.simulate` and the CLI read it).
#: Largest sensor noise [fraction of each channel's RMS].
MAX_SENSOR_NOISE: float = 1.0

PARAMETER_CONSTRAINTS: dict[str, Interval] = {
    "speed_kmh": Interval(*SPEED_RANGE_KMH, "km/h"),
    "dt": Interval(*DT_RANGE_S, "s"),
    "duration_s": Interval(0.0, MAX_DURATION_S, "s", low_open=True),
    # noise std per channel as a fraction of the channel's RMS: 1 is a signal-to-noise ratio of 0 dB, beyond it
    # the observation is mostly noise (and far beyond, clipped at the observation bounds)
    "sensor_noise": Interval(0.0, MAX_SENSOR_NOISE, "fraction of channel RMS"),
    "actuator_lag_s": Interval(0.0, 1.0, "s"),
}


def check_param(name: str, value: Any, label: str | None = None) -> float:
    """``value`` checked against :data:`PARAMETER_CONSTRAINTS` ``[name]``; errors name ``label`` (default
    ``name``), e.g. ``speed_kmh must be in [1, 250] km/h, got 0``."""
    return PARAMETER_CONSTRAINTS[name].check(label or name, value)


#: km/h per m/s.
KMH_PER_M_S: float = 3.6


def kmh_to_m_s(speed_kmh: Any) -> Any:
    """A speed [km/h] (float or array) in m/s: the one conversion from the user-facing unit to SI."""
    return speed_kmh / KMH_PER_M_S


def m_s_to_kmh(speed: Any) -> Any:
    """A speed [m/s] (float or array) in km/h, for messages and reports."""
    return speed * KMH_PER_M_S


#: Largest relative distance of ``lag_s / dt`` from a whole number that :func:`lag_steps` accepts (rounding of
#: decimal lags such as 0.07 s / 0.01 s = 7.000000000000001).
LAG_TOLERANCE: float = 1e-6


def lag_steps(lag_s: Any, dt: Any) -> int:
    """An estimation lag ``lag_s`` [s] as a whole number of samples of ``dt`` [s]: the one rule of every
    estimator, stepper and wrapper.

    ``lag_s`` must be finite and >= 0 and, unless it is 0 (which needs no ``dt``), a whole number of steps:
    ``|lag_s/dt − round(lag_s/dt)| <= 1e-6·max(1, lag_s/dt)``. Anything else raises a one-line ``ValueError``
    naming the value, the dt and the nearest valid lags.

    >>> lag_steps(0.13, 0.01)
    13
    >>> lag_steps(0.0, None)
    0
    """
    try:
        lag = float(lag_s)
    except (TypeError, ValueError):
        raise ValueError(f"lag_s must be a number >= 0 [s], got {lag_s!r}") from None
    if isinstance(lag_s, (bool, np.bool_)) or not math.isfinite(lag) or lag < 0.0:
        raise ValueError(f"lag_s must be a finite number >= 0 [s], got {lag_s!r}")
    if lag == 0.0:
        return 0
    if dt is None:
        raise ValueError(f"lag_s={lag_s!r} s needs the sample interval dt [s] to convert it to samples")
    step = positive("dt", dt, "s")
    steps = lag / step
    if abs(steps - round(steps)) > LAG_TOLERANCE * max(1.0, steps):
        below, above = math.floor(steps), math.ceil(steps)
        raise ValueError(
            f"lag_s={lag_s!r} s is not a whole number of samples of dt={dt!r} s; use a multiple of dt, e.g. "
            f"{below * step:.10g} s or {above * step:.10g} s"
        )
    return round(steps)


def in_range(name: str, value: Any, unit: str, low: float, high: float) -> float:
    """``value`` as a float if it is finite and in ``[low, high]``; else ``ValueError`` naming the range."""
    v = real_number(name, value, unit)
    if not (math.isfinite(v) and low <= v <= high):
        raise ValueError(f"{name} must be in [{low:g}, {high:g}] {unit}, got {value!r}")
    return v


def check_memory(what: str, n_bytes: float, advice: str) -> None:
    """Refuse a plan that needs more than :data:`MAX_PLANNED_BYTES` of memory, saying how much and what to do."""
    if n_bytes > MAX_PLANNED_BYTES:
        raise ValueError(
            f"{what} would need about {n_bytes / 2**30:.3g} GiB of memory (limit "
            f"{MAX_PLANNED_BYTES / 2**30:g} GiB); {advice}"
        )


def choice(name: str, value: Any, choices: Any) -> Any:
    """``value`` if it is one of ``choices``, else ``ValueError`` naming ``name``, the value and the choices."""
    valid = list(choices)
    try:
        ok = value in valid
    except TypeError:  # unhashable or incomparable values are simply not among the choices
        ok = False
    if not ok:
        raise ValueError(f"{name}={value!r} is not valid; choose one of {valid}")
    return value


def as_seed(seed: Any) -> int | None:
    """A reset seed as Gymnasium takes it: None or a Python int >= 0 (NumPy integers accepted)."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def real_action(action: Any) -> np.ndarray:
    """``action`` as float64, refusing strings, complex numbers and objects (which NumPy would convert)."""
    a = action if isinstance(action, np.ndarray) else np.asarray(action)
    if a.dtype.kind not in "biuf":
        raise ValueError(f"actions must be real numbers, got {action!r} ({a.dtype})")
    return a.astype(np.float64, copy=False)


_C = TypeVar("_C", bound="StrictConfig")


class StrictConfig:
    """Mixin of the frozen settings dataclasses (vehicle parameters, converter and summary options).

    :meth:`from_dict` builds from a mapping (nested settings from nested mappings, per :attr:`_NESTED`) and
    refuses unknown keys listing the valid ones; :meth:`to_dict` is the plain nested dict it rebuilds from;
    :meth:`replace` copies with some fields changed, validated by the class's ``__post_init__``.
    """

    _NESTED: ClassVar[dict[str, type]] = {}

    @classmethod
    def _check_keys(cls, keys: Any) -> None:
        valid = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(set(keys) - set(valid))
        if unknown:
            raise ValueError(f"unknown {cls.__name__} key(s) {unknown}; valid keys: {valid}")

    @classmethod
    def from_dict(cls: type[_C], values: Mapping[str, Any]) -> _C:
        """Build from a mapping; unknown keys raise ``ValueError`` listing the valid ones."""
        if not isinstance(values, Mapping):
            raise ValueError(f"{cls.__name__}.from_dict needs a mapping, got {type(values).__name__}")
        cls._check_keys(values)
        kw = dict(values)
        for key, typ in cls._NESTED.items():
            if isinstance(kw.get(key), Mapping):
                kw[key] = typ.from_dict(kw[key])  # type: ignore[attr-defined]
        return cls(**kw)

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (``from_dict`` rebuilds the same settings)."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    def replace(self: _C, **changes: Any) -> _C:
        """Copy with some fields changed (validated; unknown keys raise)."""
        self._check_keys(changes)
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]
