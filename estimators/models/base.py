"""The one contract every road estimator follows (:class:`RoadEstimator`).

A road estimator maps sensor signals ``u`` (``T × n_sensors``, SI units, sampled every ``dt`` seconds) to the
front-left road elevation [m]. It is a scikit-learn regressor (``BaseEstimator`` + ``RegressorMixin``: ``clone``,
``get_params`` / ``set_params``, pipelines, ``GridSearchCV`` and ``cross_val_score`` work), with five additions
a time-series estimator needs:

``lag_s`` / ``lag_steps_``
    Estimation lag: at sample ``k`` the estimator has seen inputs up to ``k + lag_steps_`` — the estimate of the
    road at ``k`` is produced ``lag_s`` seconds later. ``predict`` aligns its output with the input's time axis
    (element ``k`` estimates the road at sample ``k``), so the last ``lag_steps_`` samples are NaN.
NaN policy
    Inputs must be finite (a ``ValueError`` names the first bad sample). Outputs are NaN exactly where the
    estimator has no estimate: before its input taps exist and over the last ``lag_steps_`` samples.
``save(path)`` / ``load(path)``
    One atomic, integrity-checked file (:mod:`estimators.models.io`); a load reproduces predictions bitwise.
``stepper(n_envs)``
    The streaming form for ``n_envs`` environments (:mod:`estimators.streaming`): fed sample by sample it
    returns what ``predict`` returns on the whole record.
``score(u, y)``
    Pearson R (the paper's figure) between the estimate and ``y`` over the samples that have an estimate —
    not scikit-learn's R².
``training_conditions_`` (optional)
    What the estimator was trained on (``speeds_kmh`` range, ``road_classes``, ``noises``, ``dt``), set by the
    training commands and kept in its file; consumers warn or refuse outside it.

Learned attributes end in ``_``; ``__init__`` only stores its arguments; ``fit`` returns ``self``. Using an
unfitted estimator raises :class:`NotFittedError` (scikit-learn's). ``tests/estimators/test_contract.py`` runs one
parametrised contract test over every registered model, and scikit-learn's ``check_estimator``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import NotFittedError

from estimators.evaluation.metrics import pearson_r
from road_env.validation import lag_steps

from .io import load_checkpoint, save_checkpoint
from .records import as_input_records, as_target_records, check_finite

__all__ = [
    "NotFittedError",
    "RoadEstimator",
    "check_sensors",
    "lag_in_samples",
    "torch_single_thread",
]


@contextlib.contextmanager
def torch_single_thread() -> Iterator[None]:
    """Run torch on one intra-op thread inside the block, restoring the previous setting afterwards.

    The networks here are tiny (tens of weights, matrices of ~10³ rows): extra threads only add
    synchronisation, and when the CPU is shared they spin against other processes — measured on a 2-core
    machine under load, a 1000-epoch LM fit took 42 s with torch's default 2 threads and 1.3 s with one.
    """
    import torch

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def lag_in_samples(lag_s: Any, dt: Any) -> int:
    """``lag_s`` [s] as a whole number of samples of ``dt`` [s]: :func:`road_env.validation.lag_steps`, the one
    rule of every estimator, stepper and wrapper (a lag that is not a whole number of steps raises).

    >>> lag_in_samples(0.13, 0.01)
    13
    """
    return lag_steps(lag_s, dt)


def check_sensors(sensors: Any, *, allow_none: bool = True) -> tuple[str, ...] | None:
    """``sensors`` as a tuple of channel names (or None where allowed); a bare string is refused.

    >>> check_sensors(["heave_acc", "pitch_acc"])
    ('heave_acc', 'pitch_acc')
    """
    if sensors is None and allow_none:
        return None
    if isinstance(sensors, str):
        raise ValueError(
            f"sensors must be a sequence of channel names, got the string {sensors!r}; write ({sensors!r},)"
        )
    try:
        names = tuple(sensors)
    except TypeError:
        raise ValueError(f"sensors must be a sequence of channel names, got {sensors!r}") from None
    if not names or not all(isinstance(s, str) and s for s in names):
        raise ValueError(f"sensors must be a non-empty sequence of channel names, got {sensors!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"sensors repeat a channel: {names}")
    return names


def _to_json(value: Any) -> Any:
    if isinstance(value, (tuple, list)):
        return [_to_json(v) for v in value]
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    if dataclasses.is_dataclass(value) and hasattr(value, "to_dict"):
        return {"__params__": type(value).__name__, "values": _to_json(value.to_dict())}
    if isinstance(value, dict):
        return {k: _to_json(v) for k, v in value.items()}
    return value


def _from_json(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_from_json(v) for v in value)
    if isinstance(value, dict) and "__params__" in value:
        import road_env.vehicle as vehicle

        cls = getattr(vehicle, str(value["__params__"]), None)
        if cls is None or not hasattr(cls, "from_dict"):
            raise ValueError(f"unknown parameter class {value['__params__']!r}")
        return cls.from_dict({k: _from_json(v) for k, v in value["values"].items()})
    if isinstance(value, dict):
        return {k: _from_json(v) for k, v in value.items()}
    return value


class RoadEstimator(RegressorMixin, BaseEstimator):
    """Base class of every road estimator (the contract is in the module docstring).

    Subclasses implement ``fit``, ``predict``, ``stepper`` and the persistence hooks ``_get_state`` (fitted
    scalars for the JSON metadata and arrays as tensors) and ``_set_state`` (the reverse, validating shapes
    against the settings). They may list the scikit-learn checks they legitimately fail in
    :attr:`sklearn_expected_failures`, each with its reason.
    """

    #: An attribute that exists only on a fitted estimator.
    _fitted_marker: ClassVar[str] = "lag_steps_"

    #: scikit-learn ``check_estimator`` checks this estimator fails by design: {check name: reason}.
    sklearn_expected_failures: ClassVar[dict[str, str]] = {
        "check_fit1d": "a 1-D u is one record of one channel, (T,), as for a single-sensor estimator",
        "check_methods_subset_invariance": (
            "a time-series estimate at sample k depends on the samples before it, so a subset of rows gives "
            "other estimates"
        ),
        "check_methods_sample_order_invariance": (
            "the rows are a time series: reordering them changes the signal and so the estimate"
        ),
    }

    # ---- fitted state --------------------------------------------------------------------------------------
    def __sklearn_is_fitted__(self) -> bool:
        return hasattr(self, self._fitted_marker)

    def _check_is_fitted(self) -> None:
        if not self.__sklearn_is_fitted__():
            name = type(self).__name__
            raise NotFittedError(
                f"This {name} instance is not fitted yet; call 'fit' first (or {name}.load(path))."
            )

    @property
    def lag_s_(self) -> float:
        """The fitted lag [s] (``lag_steps_ · dt``)."""
        self._check_is_fitted()
        return self.lag_steps_ * float(self.dt or 0.0)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        tags.non_deterministic = False
        tags.target_tags.single_output = True
        tags.target_tags.multi_output = False
        return tags

    # ---- scoring -------------------------------------------------------------------------------------------
    def score(self, u: Any, y: Any, sample_weight: Any = None) -> float:
        """Pearson R between :meth:`predict` and ``y`` over the samples that have an estimate.

        Unlike scikit-learn regressors (R²), this returns R, the figure the paper reports; higher is better,
        so it works as the default score of ``GridSearchCV`` and ``cross_val_score``.
        """
        if sample_weight is not None:
            raise ValueError("sample_weight is not supported: every sample of a time series counts once")
        return self._r_of(self.predict(u), u, y)

    @staticmethod
    def _r_of(pred: Any, u: Any, y: Any) -> float:
        """Pearson R of predictions ``pred`` (in the form of ``u``) against ``y`` over their finite samples."""
        us, form = as_input_records(u)
        preds = pred if isinstance(pred, list) else ([pred] if form == "single" else list(pred))
        ys = as_target_records(y, form, [len(r) for r in us])
        p, t = np.concatenate(preds), np.concatenate(ys)
        keep = np.isfinite(p)
        if not keep.any():
            raise ValueError("the estimate has no finite sample to score (records shorter than the lag?)")
        return pearson_r(p[keep], t[keep])

    # ---- streaming -----------------------------------------------------------------------------------------
    def stepper(self, n_envs: int = 1) -> Any:
        """The streaming form of the fitted estimator for ``n_envs`` environments."""
        raise NotImplementedError(f"{type(self).__name__} has no streaming form")

    # ---- persistence ---------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the fitted estimator to one file, atomically, with an integrity digest. Returns the path."""
        self._check_is_fitted()
        meta_state, tensors = self._get_state()
        meta = {
            "params": {k: _to_json(v) for k, v in self.get_params(deep=False).items()},
            "state": {"lag_steps": int(self.lag_steps_), **meta_state},
        }
        if getattr(self, "training_conditions_", None) is not None:
            meta["conditions"] = _to_json(self.training_conditions_)
        return save_checkpoint(path, kind=type(self).__name__, meta=meta, tensors=tensors)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Any:
        """Read an estimator written by :meth:`save`; an invalid file raises ``ValueError`` saying why."""
        meta, tensors = load_checkpoint(path, kind=cls.__name__, required_meta=("params", "state"))
        valid = cls._get_param_names()
        unknown = sorted(set(meta["params"]) - set(valid))
        if unknown:
            raise ValueError(f"{path}: unknown {cls.__name__} settings {unknown}; valid: {valid}")
        try:
            est = cls(**{k: _from_json(v) for k, v in meta["params"].items()})
            est._validate_params()
            state = meta["state"]
            lag = int(state["lag_steps"])
            est._set_state(state, tensors)
            est.lag_steps_ = lag
            if "conditions" in meta:
                est.training_conditions_ = dict(meta["conditions"])
        except (KeyError, TypeError, ValueError, RuntimeError, IndexError) as exc:
            raise ValueError(f"{path} holds an incomplete or inconsistent {cls.__name__}: {exc}") from exc
        return est

    # ---- subclass hooks ------------------------------------------------------------------------------------
    def _validate_params(self) -> None:
        """Check the constructor settings (raise ``ValueError`` naming the bad one)."""

    def _get_state(self) -> tuple[dict[str, Any], dict[str, Any]]:
        raise NotImplementedError

    def _set_state(self, meta: dict[str, Any], tensors: dict[str, Any]) -> None:
        raise NotImplementedError

    def _width_message(self, n: int, expected: int, channels: str) -> str:
        """The error for an input of the wrong width (worded as scikit-learn's, naming the channels)."""
        hint = " Reshape your data: a 1-D u is one channel." if n == 1 else ""
        return (
            f"the input X has {n} features, but {type(self).__name__} is expecting {expected} features as "
            f"input ({channels}): u needs one column per channel.{hint}"
        )

    def _channels_text(self) -> str:
        sensors = getattr(self, "sensors", None)
        return f"sensors {list(sensors)}" if sensors is not None else "unnamed channels"

    def _check_inputs(self, u: Any, n_expected: int | None) -> tuple[list[np.ndarray], str]:
        """Input records (finite, one width, ``n_expected`` channels if given) and their form."""
        us, form = as_input_records(u)
        check_finite(us, "u")
        widths = {rec.shape[1] for rec in us}
        if len(widths) > 1:
            raise ValueError(f"all records of u must have the same number of channels, got {sorted(widths)}")
        n = widths.pop()
        if n_expected is not None and n != n_expected:
            raise ValueError(self._width_message(n, n_expected, self._channels_text()))
        return us, form

    @staticmethod
    def _check_targets(y: Any, us: list[np.ndarray], form: str, name: str = "y") -> list[np.ndarray]:
        """Target records matching the input records (finite)."""
        ys = as_target_records(y, form, [len(rec) for rec in us], name=name)
        check_finite(ys, name)
        return ys

    def _check_fit_data(self, u: Any, y: Any, n_expected: int | None) -> tuple[list[np.ndarray], list, str]:
        """Validated training records: :meth:`_check_inputs` and :meth:`_check_targets`. Returns
        ``(us, ys, form)``."""
        us, form = self._check_inputs(u, n_expected)
        return us, self._check_targets(y, us, form), form

    @staticmethod
    def _check_shape(name: str, array: np.ndarray, shape: Sequence[int]) -> np.ndarray:
        """``array`` if its shape is ``shape``, else a ``ValueError`` naming both (load-time validation)."""
        if tuple(array.shape) != tuple(shape):
            raise ValueError(f"{name} has shape {tuple(array.shape)} but the settings need {tuple(shape)}")
        return array
