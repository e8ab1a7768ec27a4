"""Shared skeleton of the tapped-delay estimators (:mod:`~estimators.narx`, :mod:`~estimators.bp`,
:mod:`~estimators.arx`).

It follows the scikit-learn estimator contract: ``__init__`` only stores its arguments, ``fit`` validates
them, learns attributes whose names end in ``_`` and returns ``self``; ``get_params`` / ``set_params`` /
``__repr__`` work from the ``__init__`` signature; using an unfitted estimator raises :class:`NotFittedError`.

Records and time axes
---------------------
``u`` is one record ``(T, n_inputs)`` (or ``(T,)`` for one channel), a list/tuple of such records (lengths may
differ), or a 3-D array ``(n_records, T, n_inputs)``; ``y`` matches it: ``(T,)``, a list of ``(T_i,)``, or
``(n_records, T)``. Delay rows are never built across record boundaries. Predictions come back in the same
form as ``u``.

Every estimator has a **lag** ``L = lag_s / dt`` steps: the network's target at step ``k`` is ``y[k - L]``
(lag 0: strictly causal, the target is the road at the input's own time). Predictions are aligned with the
input time axis, so the output at position ``p`` is the estimate of ``y[p]``, produced at step ``p + L``; the
last ``L`` positions, and positions whose delay taps do not exist yet, are NaN.
"""

from __future__ import annotations

import contextlib
import inspect
import math
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from .io import load_checkpoint, save_checkpoint
from .metrics import pearson_r

__all__ = [
    "BaseEstimator",
    "NotFittedError",
    "TappedDelayEstimator",
    "as_input_records",
    "as_target_records",
    "delay_rows",
    "restore_form",
    "split_validation",
    "torch_single_thread",
]


@contextlib.contextmanager
def torch_single_thread() -> Iterator[None]:
    """Run torch on one intra-op thread inside the block, restoring the previous setting afterwards.

    The networks here are tiny (tens of weights, matrices of ~10³ rows): extra threads only add
    synchronisation, and when the CPU is shared they spin against other processes — measured on a 2-core
    machine under load, a 1000-epoch LM fit took 42 s with torch's default 2 threads and 1.3 s with one.
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


class NotFittedError(ValueError, AttributeError):
    """Raised when an estimator is used (predict, score, save) before ``fit``.

    Subclasses both ``ValueError`` and ``AttributeError``, like scikit-learn's exception of the same name.
    """


def _choice(name: str, value: Any, choices: Sequence[str]) -> str:
    if value not in choices:
        raise ValueError(f"{name}={value!r} is not valid; choose one of {list(choices)}")
    return value


def _check_delays(value: Any, name: str, *, minimum: int, allow_empty: bool) -> tuple[int, ...]:
    try:
        delays = tuple(value)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of integers, got {value!r}") from None
    if not all(isinstance(d, (int, np.integer)) and not isinstance(d, bool) for d in delays):
        raise ValueError(f"{name} must contain integers, got {value!r}")
    delays = tuple(int(d) for d in delays)
    if not delays and not allow_empty:
        raise ValueError(f"{name} must not be empty")
    if any(d < minimum for d in delays):
        raise ValueError(f"{name} must be integers >= {minimum} [samples], got {delays}")
    if len(set(delays)) != len(delays):
        raise ValueError(f"{name} has repeated delays: {delays}")
    return delays


class BaseEstimator:
    """Parameter handling and fitted-state checks shared by all estimators (scikit-learn style)."""

    #: An attribute that exists only on a fitted estimator.
    _fitted_marker: ClassVar[str] = "n_inputs_"

    @classmethod
    def _get_param_names(cls) -> list[str]:
        signature = inspect.signature(cls.__init__)
        names = []
        for name, p in signature.parameters.items():
            if name == "self":
                continue
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise TypeError(f"{cls.__name__}.__init__ must not take *args or **kwargs")
            names.append(name)
        return names

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Constructor settings as a dict (``deep`` is accepted for scikit-learn compatibility)."""
        return {name: getattr(self, name) for name in self._get_param_names()}

    def set_params(self, **params: Any):
        """Set constructor settings (unknown names raise ``ValueError`` listing the valid ones); returns
        self."""
        valid = self._get_param_names()
        for name, value in params.items():
            if name not in valid:
                raise ValueError(f"invalid parameter {name!r} for {type(self).__name__}; valid: {valid}")
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = {
            n: p.default for n, p in inspect.signature(type(self).__init__).parameters.items() if n != "self"
        }
        changed = []
        for name, value in self.get_params().items():
            default = defaults.get(name, inspect.Parameter.empty)
            try:
                same = bool(value == default)
            except Exception:  # e.g. arrays; show them
                same = False
            if not same:
                changed.append(f"{name}={value!r}")
        return f"{type(self).__name__}({', '.join(changed)})"

    def __sklearn_is_fitted__(self) -> bool:
        return hasattr(self, self._fitted_marker)

    def _check_is_fitted(self) -> None:
        if not self.__sklearn_is_fitted__():
            raise NotFittedError(
                f"This {type(self).__name__} instance is not fitted yet; call 'fit' with training data first "
                f"(or {type(self).__name__}.load(path))."
            )


# ------------------------------------------------------------------------------------------------------------
# Records


def _as_2d(x: Any, name: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array: {exc}") from None
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"{name} must have shape (T,) or (T, n_inputs), got shape {arr.shape}")
    return arr


def _as_1d(x: Any, name: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array: {exc}") from None
    if arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr[:, 0]
    if arr.ndim != 1:
        raise ValueError(f"{name} must have shape (T,), got shape {arr.shape}")
    return arr


def as_input_records(u: Any, name: str = "u") -> tuple[list[np.ndarray], str]:
    """Normalise inputs to a list of float64 ``(T_i, n_inputs)`` arrays.

    Returns the records and the input's form: ``"single"`` (one 1-D/2-D array or a flat list of numbers),
    ``"list"`` (a list/tuple of records) or ``"array"`` (a 3-D array of equal-length records). Nested Python
    lists are read as a list of records; pass a NumPy array for one multi-channel record.
    """
    if isinstance(u, (list, tuple)):
        if len(u) == 0:
            raise ValueError(f"{name} is an empty list of records")
        if all(np.ndim(x) == 0 for x in u):
            return [_as_2d(u, name)], "single"
        return [_as_2d(x, f"{name}[{i}]") for i, x in enumerate(u)], "list"
    if isinstance(u, torch.Tensor):
        u = u.detach().cpu().numpy()
    arr = np.asarray(u)
    if arr.ndim == 3:
        return [_as_2d(rec, f"{name}[{i}]") for i, rec in enumerate(arr)], "array"
    return [_as_2d(arr, name)], "single"


def as_target_records(y: Any, form: str, lengths: Sequence[int], name: str = "y") -> list[np.ndarray]:
    """Normalise targets to a list of float64 ``(T_i,)`` arrays matching the input records."""
    if isinstance(y, torch.Tensor):
        y = y.detach().cpu().numpy()
    if form == "single":
        recs = [_as_1d(y, name)]
    elif form == "list":
        if not isinstance(y, (list, tuple)):
            raise ValueError(
                f"u is a list of {len(lengths)} records, so {name} must be a list of records too"
            )
        recs = [_as_1d(x, f"{name}[{i}]") for i, x in enumerate(y)]
    else:
        arr = np.asarray(y, dtype=np.float64)
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[..., 0]
        if arr.ndim != 2:
            raise ValueError(
                f"u is (n_records, T, n_inputs), so {name} must be (n_records, T); got {arr.shape}"
            )
        recs = list(arr)
    if len(recs) != len(lengths):
        raise ValueError(f"u has {len(lengths)} records but {name} has {len(recs)}")
    for i, (rec, n) in enumerate(zip(recs, lengths, strict=True)):
        if len(rec) != n:
            where = "" if form == "single" else f" in record {i}"
            raise ValueError(f"u has {n} samples but {name} has {len(rec)}{where}; lengths must match")
    return recs


def restore_form(outputs: list[np.ndarray], form: str) -> np.ndarray | list[np.ndarray]:
    """Return per-record outputs in the form the inputs came in (see :func:`as_input_records`)."""
    if form == "single":
        return outputs[0]
    if form == "list":
        return outputs
    return np.stack(outputs)


def check_finite(records: Sequence[np.ndarray], name: str) -> None:
    """Raise ``ValueError`` naming the first record and sample holding NaN or inf."""
    for i, rec in enumerate(records):
        bad = ~np.isfinite(rec)
        if bad.any():
            k = int(np.argwhere(bad)[0][0])
            where = f" (record {i})" if len(records) > 1 else ""
            raise ValueError(f"{name} contains NaN or inf{where}, first at sample {k}; clean the data first")


def delay_rows(x: np.ndarray, delays: Sequence[int], steps: np.ndarray) -> np.ndarray:
    """Tapped-delay rows ``[x[k-d0, :], x[k-d1, :], ...]`` for each step ``k`` in ``steps``.

    Parameters
    ----------
    x
        One record, ``(T,)`` or ``(T, n)``.
    delays
        Delays in samples; every ``k - d`` must lie in ``[0, T)``.
    steps
        Step indices, shape ``(K,)``.

    Returns
    -------
    ndarray of shape (K, len(delays) * n)
        Delay-major: the ``n`` channels at delay ``d0``, then at ``d1``, ...
    """
    x2 = x.reshape(len(x), -1)
    idx = np.asarray(steps)[:, None] - np.asarray(delays, dtype=np.int64)[None, :]
    return x2[idx].reshape(len(idx), -1)


def split_validation(
    counts: Sequence[int], fraction: float, mode: str, rng: np.random.Generator
) -> np.ndarray:
    """Boolean validation mask over rows grouped in records of ``counts`` rows.

    ``"random"`` picks ``round(fraction * N)`` rows anywhere (MATLAB ``dividerand``); ``"tail"`` takes the
    last ``round(fraction * n_i)`` rows of each record, so validation data follow the training data in time. A
    positive fraction always keeps at least one validation row and one training row per split unit when
    possible.
    """
    total = int(sum(counts))
    mask = np.zeros(total, dtype=bool)
    if fraction <= 0.0 or total < 2:
        return mask
    if mode == "random":
        n_val = min(max(1, round(fraction * total)), total - 1)
        mask[rng.permutation(total)[:n_val]] = True
        return mask
    start = 0
    for n in counts:
        if n >= 2:
            n_val = min(max(1, round(fraction * n)), n - 1)
            mask[start + n - n_val : start + n] = True
        start += n
    return mask


def _to_json(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_to_json(v) for v in value]
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    return value


def _from_json(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_from_json(v) for v in value)
    return value


class TappedDelayEstimator(BaseEstimator):
    """Common fit / predict / score / save / load skeleton of NARX, BP and ARX.

    Subclasses store ``input_delays``, ``lag_s``, ``dt`` and ``sensors`` (and ``feedback_delays`` if they feed
    back) and implement ``_fit``, ``_simulate`` (closed loop, step axis), ``_one_step`` (true feedback) and
    the state hooks ``_get_state`` / ``_set_state`` used by save files.
    """

    # ---- settings ------------------------------------------------------------------------------------------
    def _input_delays(self) -> tuple[int, ...]:
        return _check_delays(self.input_delays, "input_delays", minimum=0, allow_empty=False)

    def _feedback_delays(self) -> tuple[int, ...]:
        return _check_delays(self.feedback_delays, "feedback_delays", minimum=1, allow_empty=False)

    def _lag_steps(self) -> int:
        lag_s = float(self.lag_s)
        if not math.isfinite(lag_s) or lag_s < 0.0:
            raise ValueError(f"lag_s must be a finite number >= 0 [s], got {self.lag_s!r}")
        if self.dt is not None and (not math.isfinite(float(self.dt)) or float(self.dt) <= 0.0):
            raise ValueError(f"dt must be a positive sample interval [s] or None, got {self.dt!r}")
        if lag_s == 0.0:
            return 0
        if self.dt is None:
            raise ValueError(f"lag_s={lag_s} s needs the sample interval dt [s] to convert it to samples")
        steps = lag_s / float(self.dt)
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError(f"lag_s={lag_s} s is not a whole number of samples of dt={self.dt} s")
        return round(steps)

    def _validate_base_params(self) -> None:
        self._input_delays()
        self._feedback_delays()
        self._lag_steps()
        if self.sensors is not None and (
            isinstance(self.sensors, str) or not all(isinstance(s, str) for s in self.sensors)
        ):
            raise ValueError(f"sensors must be None or a sequence of channel names, got {self.sensors!r}")

    def _validate_params(self) -> None:
        self._validate_base_params()

    def _min_length(self, lag_steps: int) -> int:
        delays = self._input_delays() + self._feedback_delays()
        return max(delays) + 1 + lag_steps

    def _sensor_text(self) -> str:
        return f"sensors {list(self.sensors)}" if self.sensors is not None else "unnamed channels"

    # ---- data checks ---------------------------------------------------------------------------------------
    def _check_inputs(self, u: Any, n_expected: int | None, lag_steps: int) -> tuple[list[np.ndarray], str]:
        us, form = as_input_records(u)
        check_finite(us, "u")
        counts = {rec.shape[1] for rec in us}
        if len(counts) > 1:
            raise ValueError(f"all records of u must have the same number of channels, got {sorted(counts)}")
        n = counts.pop()
        if n_expected is not None and n != n_expected:
            raise ValueError(
                f"u has {n} input channel(s) but this {type(self).__name__} expects {n_expected} "
                f"({self._sensor_text()})"
            )
        min_len = self._min_length(lag_steps)
        for i, rec in enumerate(us):
            if len(rec) < min_len:
                where = f" record {i}" if len(us) > 1 else ""
                raise ValueError(
                    f"u{where} has {len(rec)} samples; at least {min_len} are needed (max delay + 1 + lag)"
                )
        return us, form

    def _check_targets(self, y: Any, us: list[np.ndarray], form: str, name: str) -> list[np.ndarray]:
        ys = as_target_records(y, form, [len(rec) for rec in us], name=name)
        check_finite(ys, name)
        return ys

    # ---- scikit-learn API ----------------------------------------------------------------------------------
    def fit(self, u: Any, y: Any):
        """Fit to inputs ``u`` and targets ``y`` (shapes: see the module docstring); returns self."""
        if hasattr(self, self._fitted_marker):
            delattr(self, self._fitted_marker)
        self._validate_params()
        lag = self._lag_steps()
        n_expected = len(self.sensors) if self.sensors is not None else None
        us, form = self._check_inputs(u, n_expected, lag)
        ys = self._check_targets(y, us, form, "y")
        self.lag_steps_ = lag
        with torch_single_thread():
            self._fit(us, ys)
        self.n_inputs_ = us[0].shape[1]
        return self

    def _align(self, steps_out: np.ndarray) -> np.ndarray:
        """Step axis (target ``y[k - L]`` at step ``k``) → input time axis; the last ``L`` samples are NaN."""
        lag = self.lag_steps_
        if lag == 0:
            return steps_out
        out = np.full_like(steps_out, np.nan)
        out[: len(out) - lag] = steps_out[lag:]
        return out

    def predict(self, u: Any) -> np.ndarray | list[np.ndarray]:
        """Closed-loop (deployable) estimate of ``y`` from ``u`` only; aligned with ``u``'s time axis."""
        self._check_is_fitted()
        us, form = self._check_inputs(u, self.n_inputs_, self.lag_steps_)
        with torch_single_thread():
            steps = self._simulate(us)
        return restore_form([self._align(s) for s in steps], form)

    def predict_open_loop(self, u: Any, y_true: Any) -> np.ndarray | list[np.ndarray]:
        """Series-parallel estimate: the *true* past targets ``y_true`` are fed back (paper protocol)."""
        self._check_is_fitted()
        us, form = self._check_inputs(u, self.n_inputs_, self.lag_steps_)
        ys = self._check_targets(y_true, us, form, "y_true")
        with torch_single_thread():
            steps = self._one_step(us, ys)
        return restore_form([self._align(s) for s in steps], form)

    @staticmethod
    def _pearson(pred: Any, y: Any, form: str, lengths: list[int]) -> float:
        preds = pred if isinstance(pred, list) else ([pred] if form == "single" else list(pred))
        ys = as_target_records(y, form, lengths)
        p = np.concatenate(preds)
        t = np.concatenate(ys)
        keep = np.isfinite(p)
        return pearson_r(p[keep], t[keep])

    def score(self, u: Any, y: Any) -> float:
        """Pearson correlation R between the closed-loop :meth:`predict` and ``y`` over the defined samples.

        Unlike scikit-learn regressors (R²), this returns R, the figure the paper and its Table 3 report.
        """
        us, form = as_input_records(u)
        return self._pearson(self.predict(u), y, form, [len(r) for r in us])

    def score_open_loop(self, u: Any, y: Any) -> float:
        """Pearson R of :meth:`predict_open_loop` (true targets fed back) against ``y``."""
        us, form = as_input_records(u)
        return self._pearson(self.predict_open_loop(u, y), y, form, [len(r) for r in us])

    # ---- persistence ---------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the fitted estimator to one file, atomically (see :mod:`estimators.io`). Returns the path."""
        self._check_is_fitted()
        meta_state, tensors = self._get_state()
        meta = {
            "params": {k: _to_json(v) for k, v in self.get_params().items()},
            "state": {"n_inputs": self.n_inputs_, "lag_steps": self.lag_steps_, **meta_state},
        }
        return save_checkpoint(path, kind=type(self).__name__, meta=meta, tensors=tensors)

    @classmethod
    def load(cls, path: str | os.PathLike[str]):
        """Read an estimator written by :meth:`save`; an invalid file raises ``ValueError`` saying why."""
        meta, tensors = load_checkpoint(path, kind=cls.__name__, required_meta=("params", "state"))
        try:
            est = cls(**{k: _from_json(v) for k, v in meta["params"].items()})
            est._validate_params()
            state = meta["state"]
            lag = int(state["lag_steps"])
            n_inputs = int(state["n_inputs"])
            est.lag_steps_ = lag
            est._set_state(state, tensors, n_inputs)
            est.n_inputs_ = n_inputs
        except (KeyError, TypeError, ValueError, RuntimeError) as exc:
            raise ValueError(f"{path} holds an incomplete or inconsistent {cls.__name__}: {exc!r}") from exc
        return est

    # ---- subclass hooks ------------------------------------------------------------------------------------
    def _fit(self, us: list[np.ndarray], ys: list[np.ndarray]) -> None:
        raise NotImplementedError

    def _simulate(self, us: list[np.ndarray]) -> list[np.ndarray]:
        raise NotImplementedError

    def _one_step(self, us: list[np.ndarray], ys: list[np.ndarray]) -> list[np.ndarray]:
        raise NotImplementedError

    def _get_state(self) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
        raise NotImplementedError

    def _set_state(self, meta: dict[str, Any], tensors: dict[str, torch.Tensor], n_inputs: int) -> None:
        raise NotImplementedError

    # ---- shared row construction ---------------------------------------------------------------------------
    def _open_loop_rows(
        self, u: np.ndarray, y: np.ndarray | None, lag: int
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Regressor rows with *true* feedback for one record.

        Row for step ``k``: ``[u[k-d] for d in input_delays] + [y[k-L-d] for d in feedback_delays]``, target
        ``y[k-L]``, for every ``k`` whose taps exist. Returns ``(X, target, steps)``; with ``y=None`` only the
        input part is built (estimators without feedback).
        """
        du = self._input_delays()
        dy = self._feedback_delays()
        first = max(max(du), lag + max(dy)) if dy else max(max(du), lag)
        steps = np.arange(first, len(u))
        x = delay_rows(u, du, steps)
        if y is None:
            return x, None, steps
        if dy:
            x = np.concatenate([x, delay_rows(y, dy, steps - lag)], axis=1)
        return x, y[steps - lag], steps
