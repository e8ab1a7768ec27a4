"""Reading and validating measured sensor logs (CSV) for road estimation (``road-env estimate``).

A log is a text table with a header row: a ``time`` column [s] and one column per sensor channel, named as the
channels of :mod:`road_env.vehicle` and in SI units — ``heave_acc`` [m/s²], ``pitch_acc`` [rad/s²],
``roll_acc`` [rad/s²] — plus optionally ``speed`` [m/s]. Other columns are ignored (and listed in the notes).
The table itself (encoding, delimiter, comments, numbers, empty cells) is read by :mod:`estimators.app.tables`;
this module checks what the columns mean. Every refusal is a ``ValueError`` with a one-line reason:

* **Missing columns**: refused, naming the missing ones, the ones the model needs and the ones present.
* **Time**: must increase strictly; the first line where it does not is named. A median step of 1 or more is
  refused as milliseconds (or micro- / nanoseconds) with the conversion to make. Absolute (epoch) times are
  fine and kept exactly.
* **Sampling**: the median interval ``h`` is the log's sample interval. Intervals within ±``max_jitter``
  (default 10 %) of ``h`` are accepted; an interval above ``1.5 h`` is a *gap* and is refused (split the log);
  other irregularity is refused too. A jittery log, or one sampled at another rate than the model's ``dt``, is
  resampled onto the uniform grid ``t0 + k·dt`` by linear interpolation, with a note. A log more than twice as
  coarse as ``dt`` is refused (interpolation cannot restore the missing bandwidth); a finer one is low-pass
  filtered (zero-phase Butterworth at 80 % of the new Nyquist frequency) before it is interpolated.
* **Signals**: a sensor column that is constant (all zero, say) carries no road and is refused; samples beyond
  20 times a column's robust RMS (1.4826 × median absolute deviation) are reported in a note as likely glitches,
  with the first line.
* **Units** (heuristics for the paper's car; ``check_units=False`` skips them): ``heave_acc`` with a mean
  within 1 m/s² of g (gravity included) gets its mean removed, with a note; ``heave_acc`` RMS above
  100 m/s² (≈ 10 g) is refused as mm/s² or a wrong column; an angular channel whose RMS is more than
  ``6×`` (pitch) or ``12×`` (roll) that of ``heave_acc`` is refused as deg/s² (or heave in g); one below
  ``0.05×`` as heave in mm/s² (the paper's car gives 1–1.3× for pitch and 1.3–2.4× for roll, classes A–H,
  30–120 km/h). A ``speed`` column must be positive and finite; a median above 70 m/s (252 km/h) is refused
  as km/h, one above 45 m/s (162 km/h) gets a note.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from road_env.validation import m_s_to_kmh

from .tables import detect_delimiter, open_table, read_columns

__all__ = ["GRAVITY", "LogData", "detect_delimiter", "read_header", "read_log"]

GRAVITY = 9.80665
_SPIKE_FACTOR = 20.0  # × robust RMS: a sample beyond it is reported as a likely glitch
# Largest plausible RMS ratio to heave_acc (rad/s² per m/s²), and what the paper's car gives (classes A–H,
# 30–120 km/h).
_ANGULAR = {"pitch_acc": (6.0, "1–1.3"), "roll_acc": (12.0, "1.3–2.4")}
_HEAVE_RMS_MAX = 100.0  # m/s²
_SPEED_MAX = 70.0  # m/s; above: refused as km/h
_SPEED_NOTE = 45.0  # m/s; above: a note that it may be km/h


class LogData(tuple):
    """``(time, columns, notes)`` as returned by :func:`read_log` (a plain 3-tuple; names for convenience)."""

    __slots__ = ()

    def __new__(cls, time: np.ndarray, columns: dict[str, np.ndarray], notes: list[str]):
        return super().__new__(cls, (time, columns, notes))

    @property
    def time(self) -> np.ndarray:
        return self[0]

    @property
    def columns(self) -> dict[str, np.ndarray]:
        return self[1]

    @property
    def notes(self) -> list[str]:
        return self[2]


def read_header(path: str | os.PathLike[str]) -> tuple[list[str], str]:
    """Column names and delimiter of a log (:func:`estimators.app.tables.open_table`)."""
    table = open_table(path)
    return table.names, table.delimiter


def _check_time(path: Path, t: np.ndarray, line_nos: np.ndarray) -> None:
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0.0)
    if bad.size:
        k = int(bad[0]) + 1
        what = "repeats" if d[k - 1] == 0.0 else "goes back"
        raise ValueError(
            f"{path}: time is not increasing — at line {line_nos[k]} it {what} "
            f"({t[k]:.6g} s after {t[k - 1]:.6g} s at line {line_nos[k - 1]}); sort the log by time and drop "
            "duplicate rows"
        )


def _sampling(path: Path, t: np.ndarray, line_nos: np.ndarray, max_jitter: float) -> tuple[float, float]:
    """Median sample interval and largest relative deviation from it; raises on gaps or irregularity."""
    d = np.diff(t)
    h = float(np.median(d))
    dev = np.abs(d - h) / h
    worst = float(dev.max())
    if worst <= max_jitter:
        return h, worst
    gaps = np.flatnonzero(d > 1.5 * h)
    if gaps.size:
        k = int(gaps[0])
        more = f" ({gaps.size} gaps in all)" if gaps.size > 1 else ""
        raise ValueError(
            f"{path}: gap in the time column — {d[k]:.6g} s between lines {line_nos[k]} and {line_nos[k + 1]} "
            f"where the sample interval is {h:.6g} s{more}; split the log at the gap(s)"
        )
    k = int(np.argmax(dev))
    raise ValueError(
        f"{path}: irregular sampling — intervals deviate by up to {worst:.0%} from the median {h:.6g} s "
        f"(first worst at line {line_nos[k + 1]}; at most {max_jitter:.0%} is resampled)"
    )


def _resample(
    t: np.ndarray, cols: dict[str, np.ndarray], h: float, dt: float
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    import scipy.signal

    n = math.floor((t[-1] - t[0]) / dt + 1e-9) + 1
    grid = t[0] + dt * np.arange(n)
    out = {}
    for name, x in cols.items():
        if h < dt / 1.5 and name != "speed" and len(x) > 30:
            # Downsampling: remove what the new rate cannot represent before interpolating.
            sos = scipy.signal.butter(4, 0.8 * (0.5 / dt), fs=1.0 / h, output="sos")
            x = scipy.signal.sosfiltfilt(sos, x)
        out[name] = np.interp(grid, t, x)
    return grid, out


def _check_time_unit(path: Path, h: float) -> None:
    """A median step of a second or more is no vehicle log: say which unit the time column is probably in."""
    if h < 1.0:
        return
    for limit, unit, factor in (
        (1e6, "nanoseconds", "1e9"),
        (1e3, "microseconds", "1e6"),
        (1.0, "milliseconds", "1000"),
    ):
        if h >= limit:
            raise ValueError(
                f"{path}: the time column steps by {h:.6g} per sample — it looks like {unit}; divide it by "
                f"{factor} to get seconds"
            )


def _check_signals(path: Path, cols: dict[str, np.ndarray], line_nos: np.ndarray, notes: list[str]) -> None:
    for name, x in cols.items():
        if name == "speed":
            continue
        if float(np.ptp(x)) == 0.0:
            raise ValueError(
                f"{path}: column {name!r} is constant ({x[0]:.6g}) over the whole log: it carries no signal"
            )
        med = float(np.median(x))
        scale = 1.4826 * float(np.median(np.abs(x - med)))
        if scale > 0.0:
            spikes = np.flatnonzero(np.abs(x - med) > _SPIKE_FACTOR * scale)
            if spikes.size:
                k = int(spikes[0])
                notes.append(
                    f"{name} has {spikes.size} sample(s) beyond {_SPIKE_FACTOR:g}× its robust RMS ({scale:.3g}), "
                    f"first {x[k]:.4g} at line {int(line_nos[k])}: a sensor glitch? the estimate there is unreliable"
                )


def _check_units(path: Path, cols: dict[str, np.ndarray], notes: list[str]) -> None:
    if "heave_acc" in cols:
        x = cols["heave_acc"]
        mean = float(np.mean(x))
        if abs(abs(mean) - GRAVITY) < 1.0:
            cols["heave_acc"] = x - mean
            notes.append(
                f"heave_acc has a mean of {mean:.3g} m/s² ≈ g (gravity included): its mean was removed"
            )
        heave_rms = float(np.sqrt(np.mean((cols["heave_acc"] - np.mean(cols["heave_acc"])) ** 2)))
        if heave_rms > _HEAVE_RMS_MAX:
            raise ValueError(
                f"{path}: heave_acc RMS is {heave_rms:.4g} m/s², implausible for a car body "
                f"(> {_HEAVE_RMS_MAX:g} m/s²); is it in mm/s² or the wrong column? The model needs m/s²"
            )
        for name, (limit, typical) in _ANGULAR.items():
            if name not in cols or heave_rms == 0.0:
                continue
            ratio = float(np.std(cols[name])) / heave_rms
            if ratio > limit:
                raise ValueError(
                    f"{path}: {name} RMS is {ratio:.3g}× heave_acc's (the paper's car gives {typical}× with "
                    f"rad/s² and m/s²); is {name} in deg/s² (multiply by π/180) or heave_acc in g (× 9.81)?"
                )
            if ratio < 0.05:
                raise ValueError(
                    f"{path}: {name} RMS is only {ratio:.3g}× heave_acc's (a car gives about 1×); is heave_acc "
                    "in mm/s² (divide by 1000)?"
                )
    if "speed" in cols:
        v = cols["speed"]
        if np.any(v <= 0.0):
            k = int(np.flatnonzero(v <= 0.0)[0])
            raise ValueError(
                f"{path}: speed must be > 0 m/s throughout (sample {k} is {v[k]:.4g}); cut standstill "
                "out of the log"
            )
        med = float(np.median(v))
        if _SPEED_NOTE < med <= _SPEED_MAX:
            notes.append(
                f"median speed {med:.4g} m/s = {m_s_to_kmh(med):.4g} km/h is high; if the speed column is in km/h, "
                "divide it by 3.6"
            )
        if med > _SPEED_MAX:
            raise ValueError(
                f"{path}: median speed {med:.4g} m/s (= {m_s_to_kmh(med):.4g} km/h) is implausible; is the speed "
                "column in km/h? It must be in m/s"
            )


def read_log(
    path: str | os.PathLike[str],
    required: tuple[str, ...] | list[str],
    optional: tuple[str, ...] | list[str] = (),
    *,
    dt: float | None = None,
    max_jitter: float = 0.1,
    check_units: bool = True,
) -> LogData:
    """Read a sensor log, validate it and put it on a uniform time grid (see the module docstring).

    Parameters
    ----------
    path
        CSV file with a header row.
    required
        Channel columns that must be present (besides ``time``), e.g. a model's ``sensors``.
    optional
        Columns read when present (e.g. ``("speed",)``).
    dt
        Target sample interval [s] (the model's). ``None`` keeps the log's own median interval.
    max_jitter
        Largest accepted deviation of one sample interval from the median, as a fraction of it.
    check_units
        Apply the unit heuristics.

    Returns
    -------
    LogData
        ``(time, columns, notes)``: the uniform time grid [s] (``time[0]`` is the log's first time), a dict of
        the required and present optional columns on that grid, and human-readable notes on what was done
        (resampling, delimiter, ignored columns, gravity removal).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        With a one-line reason, for every problem listed in the module docstring.
    """
    path = Path(path)
    required = tuple(required)
    optional = tuple(o for o in optional if o not in required)
    if not 0.0 < max_jitter < 0.5:
        raise ValueError(f"max_jitter must be a fraction in (0, 0.5), got {max_jitter!r}")
    if dt is not None and not (math.isfinite(float(dt)) and float(dt) > 0.0):
        raise ValueError(f"dt must be a positive sample interval [s], got {dt!r}")
    table = open_table(path)
    names = table.names
    notes: list[str] = []
    if table.delimiter != ",":
        notes.append(f"read with {table.delimiter_name} as the delimiter")
    missing = [c for c in ("time", *required) if c not in names]
    if missing:
        raise ValueError(
            f"{path}: missing column(s) {missing}; the model needs time [s] and {list(required)}"
            f"{' (optional: ' + ', '.join(optional) + ')' if optional else ''}; the log has {names}"
        )
    used = ["time", *required, *(o for o in optional if o in names)]
    ignored = [n for n in names if n not in used]
    if ignored:
        notes.append(f"ignored column(s) {ignored}")
    cols, line_nos = read_columns(table, used)
    t = cols.pop("time")
    _check_time(path, t, line_nos)
    _check_time_unit(path, float(np.median(np.diff(t))))
    h, jitter = _sampling(path, t, line_nos, max_jitter)
    _check_signals(path, cols, line_nos, notes)
    target = h if dt is None else float(dt)
    if dt is not None and h > 2.0 * target:
        raise ValueError(
            f"{path}: the log is sampled every {h:.6g} s, more than twice the model's dt {target:g} s; "
            f"log at {1.0 / target:g} Hz or more"
        )
    if jitter > 1e-6 or abs(h - target) > 1e-6 * target:
        why = []
        if jitter > 1e-6:
            why.append(f"sample intervals vary by up to {jitter:.1%} of their median {h:.6g} s")
        if abs(h - target) > 1e-6 * target:
            why.append(f"the log's interval {h:.6g} s differs from the model's dt {target:g} s")
        t, cols = _resample(t, cols, h, target)
        notes.append(f"resampled to dt = {target:g} s by linear interpolation ({'; '.join(why)})")
    if check_units:
        _check_units(path, cols, notes)
    return LogData(t, cols, notes)
