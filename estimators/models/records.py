"""Input forms every estimator accepts, and the tapped-delay rows built from them.

``u`` is one record — any 2-D array-like ``(T, n_inputs)`` (rows = samples, as scikit-learn's ``X``; nested
Python lists included) or ``(T,)`` for one channel —, a list/tuple of NumPy arrays or tensors (one record each,
lengths may differ), or a 3-D array ``(n_records, T, n_inputs)``; ``y`` matches it: ``(T,)``, a list of
``(T_i,)`` arrays, or ``(n_records, T)``. Predictions come back in the form ``u`` came in
(:func:`restore_form`). Rows are never built across record boundaries. Sparse, complex and non-numeric input
is refused, and so is a record with no sample or no channel (in scikit-learn's words).

>>> import numpy as np
>>> recs, form = as_input_records(np.zeros((5, 2)))
>>> form, recs[0].shape
('single', (5, 2))
>>> delay_rows(np.arange(5.0), (1, 2), np.array([2, 3, 4]))
array([[1., 0.],
       [2., 1.],
       [3., 2.]])
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.exceptions import DataConversionWarning

from road_env.validation import InputTypeError

__all__ = [
    "as_input_records",
    "as_target_records",
    "check_finite",
    "delay_rows",
    "restore_form",
    "split_validation",
]


def _as_array(x: Any, name: str) -> np.ndarray:
    if hasattr(x, "detach"):  # a torch tensor
        x = x.detach().cpu().numpy()
    if hasattr(x, "tocsr") or hasattr(x, "sparse"):
        raise InputTypeError(
            f"{name}: sparse input is not supported; pass a dense array (e.g. {name}.toarray())"
        )
    arr = np.asarray(x)
    if arr.dtype.kind == "c":
        raise ValueError(f"Complex data not supported in {name}; signals must be real")
    try:
        return arr.astype(np.float64, copy=False)
    except TypeError as exc:
        raise InputTypeError(f"{name} must be a numeric array: {exc}") from None
    except ValueError as exc:
        raise ValueError(f"{name} must be a numeric array: {exc}") from None


def _as_2d(x: Any, name: str) -> np.ndarray:
    arr = _as_array(x, name)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise ValueError(f"{name} must have shape (T,) or (T, n_inputs), got shape {arr.shape}")
    if arr.shape[1] == 0:
        raise ValueError(f"0 feature(s) (shape={arr.shape}) while a minimum of 1 is required in {name}.")
    if arr.shape[0] == 0:
        raise ValueError(f"0 sample(s) (shape={arr.shape}) while a minimum of 1 is required in {name}.")
    return arr


def _as_1d(x: Any, name: str) -> np.ndarray:
    arr = _as_array(x, name)
    if arr.ndim == 2 and arr.shape[1] == 1:
        warnings.warn(
            f"A column-vector y was passed when a 1d array was expected ({name}); its one column is used",
            DataConversionWarning,
            stacklevel=4,
        )
        arr = arr[:, 0]
    if arr.ndim != 1:
        raise ValueError(f"{name} must have shape (T,), got shape {arr.shape}")
    return arr


def _is_record_list(u: Any) -> bool:
    """A list/tuple of arrays (or tensors), one record each — not a nested list of numbers (one 2-D array)."""
    return isinstance(u, (list, tuple)) and any(getattr(x, "ndim", 0) >= 1 for x in u)


def as_input_records(u: Any, name: str = "u") -> tuple[list[np.ndarray], str]:
    """Normalise inputs to a list of float64 ``(T_i, n_inputs)`` arrays.

    Returns the records and the input's form: ``"single"`` (one 1-D/2-D array-like), ``"list"`` (a list/tuple
    of arrays, one record each) or ``"array"`` (a 3-D array of equal-length records).
    """
    if u is None:
        raise ValueError(f"{name} is None; expected sensor signals (T, n_inputs)")
    if _is_record_list(u):
        return [_as_2d(x, f"{name}[{i}]") for i, x in enumerate(u)], "list"
    if isinstance(u, (list, tuple)) and len(u) == 0:
        raise ValueError(f"{name} is empty: 0 sample(s) while a minimum of 1 is required.")
    arr = _as_array(u, name)
    if arr.ndim == 3:
        if arr.shape[0] == 0:
            raise ValueError(f"{name} has 0 records (shape={arr.shape})")
        return [_as_2d(rec, f"{name}[{i}]") for i, rec in enumerate(arr)], "array"
    return [_as_2d(arr, name)], "single"


def as_target_records(y: Any, form: str, lengths: Sequence[int], name: str = "y") -> list[np.ndarray]:
    """Normalise targets to a list of float64 ``(T_i,)`` arrays matching the input records."""
    if y is None:
        raise ValueError(f"this estimator requires y to be passed, but the target {name} is None")
    if form == "single":
        recs = [_as_1d(y, name)]
    elif form == "list":
        if not isinstance(y, (list, tuple)):
            raise ValueError(
                f"u is a list of {len(lengths)} records, so {name} must be a list of records too"
            )
        recs = [_as_1d(x, f"{name}[{i}]") for i, x in enumerate(y)]
    else:
        arr = _as_array(y, name)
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
    x : ndarray, shape (T,) or (T, n)
        One record.
    delays : sequence of int
        Delays in samples; every ``k - d`` must lie in ``[0, T)``.
    steps : ndarray, shape (K,)
        Step indices.

    Returns
    -------
    ndarray, shape (K, len(delays) * n)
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
