"""Sample times of a phone export made strictly increasing, where the logger's slips can be undone.

Real exports (phyphox, sensor loggers) carry a few timing slips in tens of thousands of rows: a row written
twice, two samples stamped with the same time, a sample stamped a little before the one it follows. Refusing the
whole drive for those would refuse most real drives. :func:`repair_times` undoes them and says what it did; it
refuses, in one line that names the row and the times, only what cannot be undone — time jumping back by more than
a few sample intervals, which is out-of-order data over a span or a second recording appended to the first.

The rules, with ``dt`` the median positive interval:

1. **Jitter**: a sample stamped at most :data:`JITTER_INTERVALS` × ``dt`` before the previous one is put back in
   time order (a stable sort). A larger backward jump is refused: "time restarts" when it lands in the first half
   of what was recorded so far (two recordings in one file), else "time runs backwards".
2. **Exact duplicates**: a row equal to the previous one in time and in every value (NaN equal to NaN) is
   dropped.
3. **Repeated times**: a run of ``r`` samples with one time and different values is spread evenly up to the next
   time when that leaves each at least :data:`SPREAD_INTERVALS` × ``dt`` (late stamps: the gap after the run is
   the missing interval); otherwise (an extra sample) the run is merged into one sample, the mean of its finite
   values.
"""

from __future__ import annotations

import numpy as np

__all__ = ["JITTER_INTERVALS", "SPREAD_INTERVALS", "repair_times"]

#: Largest backward step that is read as stamping jitter and sorted, in median sample intervals.
JITTER_INTERVALS: float = 2.0
#: Smallest spacing, in median sample intervals, at which samples sharing a time are spread rather than merged.
SPREAD_INTERVALS: float = 0.75


def _rows_equal(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per row: ``a`` equals ``b`` in every column, NaN equal to NaN."""
    return np.all((a == b) | (np.isnan(a) & np.isnan(b)), axis=1)


def _undo_jitter(t: np.ndarray, values: np.ndarray, dt: float, source: str, what: str, notes: list[str]):
    d = np.diff(t)
    back = np.flatnonzero(d < 0.0)
    if not back.size:
        return t, values
    k = int(back[np.argmax(-d[back])])
    step = float(-d[k])
    if step > JITTER_INTERVALS * dt:
        row = k + 2  # data rows count from 1; sample k + 1 is the one that jumps back
        if t[k + 1] <= t[0] + 0.5 * (t[k] - t[0]):
            raise ValueError(
                f"{source}: {what} time restarts at data row {row} ({t[k + 1]:.6g} s after {t[k]:.6g} s): "
                "two recordings in one file? Export or split them as separate logs"
            )
        raise ValueError(
            f"{source}: {what} time runs backwards by {step:.6g} s at data row {row} ({t[k + 1]:.6g} s after "
            f"{t[k]:.6g} s), more than {JITTER_INTERVALS:g} sample intervals of {dt:.3g} s: the rows are out "
            "of order over a span"
        )
    order = np.argsort(t, kind="stable")
    notes.append(
        f"{source}: {back.size} {what} sample(s) stamped up to {step:.3g} s before the previous one (jitter), "
        "put in time order"
    )
    return t[order], values[order]


def _repeated_times(t: np.ndarray, values: np.ndarray, dt: float, source: str, what: str, notes: list[str]):
    same = np.diff(t) == 0.0
    if not same.any():
        return t, values
    exact = np.concatenate([[False], same & _rows_equal(values[1:], values[:-1])])
    if exact.any():
        t, values = t[~exact], values[~exact]
        notes.append(f"{source}: {int(exact.sum())} exact duplicate {what} row(s) dropped")
    starts = np.concatenate([[True], np.diff(t) > 0.0])
    if starts.all():
        return t, values
    first = np.flatnonzero(starts)
    size = np.diff(np.append(first, t.size))
    t = t.astype(float, copy=True)
    merge = np.zeros(t.size, bool)
    n_spread = 0
    for i, r in zip(first[size > 1], size[size > 1], strict=True):
        nxt = i + r
        if nxt < t.size and (t[nxt] - t[i]) / r >= SPREAD_INTERVALS * dt:
            t[i:nxt] = t[i] + np.arange(r) * ((t[nxt] - t[i]) / r)
            n_spread += r - 1
        else:
            merge[i + 1 : nxt] = True
    if n_spread:
        notes.append(
            f"{source}: {n_spread} {what} sample(s) sharing a time with the previous one spread up to the next "
            "sample (late stamps)"
        )
    if merge.any():
        group = np.cumsum(~merge) - 1
        finite = np.isfinite(values)
        sums = np.zeros((group[-1] + 1, values.shape[1]))
        counts = np.zeros_like(sums)
        np.add.at(sums, group, np.where(finite, values, 0.0))
        np.add.at(counts, group, finite)
        with np.errstate(invalid="ignore", divide="ignore"):
            values = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
        t = t[~merge]
        notes.append(
            f"{source}: {int(merge.sum())} {what} sample(s) sharing a time with the previous one merged into it "
            "(mean)"
        )
    return t, values


def repair_times(
    t: np.ndarray, values: np.ndarray, *, source: str, what: str
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Strictly increasing sample times ``t`` (n,) [s] with their ``values`` (n, m), by the rules of the module
    docstring, and one note per repair (empty when nothing was wrong).

    Raises
    ------
    ValueError
        One line naming ``source``, the row and the times: time jumps back by more than
        :data:`JITTER_INTERVALS` sample intervals, or never increases.
    """
    t = np.asarray(t, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64).reshape(t.size, -1)
    notes: list[str] = []
    d = np.diff(t)
    if np.all(d > 0.0):
        return t, values, notes
    positive = d[d > 0.0]
    if not positive.size:
        raise ValueError(f"{source}: {what} time never increases ({t.size} rows at {t[0]:.6g} s)")
    dt = float(np.median(positive))
    t, values = _undo_jitter(t, values, dt, source, what, notes)
    t, values = _repeated_times(t, values, dt, source, what, notes)
    return t, values, notes
