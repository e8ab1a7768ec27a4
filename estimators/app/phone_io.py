"""Readers for raw phone / IMU logs: a phyphox export folder or one generic CSV table.

Both give a :class:`RawImuLog`: the accelerometer's specific force and the gyroscope's rate in the *phone's*
axes, each on its own clock, and the GPS fixes (time, Doppler speed, latitude, longitude) where the log has them.
Nothing is rotated, filtered or resampled here (that is :mod:`estimators.app.phone`).

Sign convention of the accelerometer: **specific force**, the reading of a phone at rest on a table is +9.81 m/s²
along the axis pointing up (what Android and phyphox's "Accelerometer" report). The gyroscope gives the phone's
angular rate [rad/s] about its own axes, right-handed.

phyphox folder (the "CSV" export of an experiment with the accelerometer, gyroscope and location sensors):

* ``Accelerometer.csv``: ``Time (s), X (m/s^2), Y (m/s^2), Z (m/s^2)`` (gravity included);
* ``Gyroscope.csv``: ``Time (s), X (rad/s), Y (rad/s), Z (rad/s)``;
* ``Location.csv`` (optional): ``Time (s), Latitude (°), Longitude (°), Height (m), Velocity (m/s), ...``;
  a velocity of −1 means "unknown" and is read as NaN.

``Linear Accelerometer.csv`` (gravity removed by the phone's own fusion) is ignored: the converter removes gravity
itself, from the raw specific force. Comma, semicolon and tab separators are read; the semicolon export with
decimal commas is converted.

Generic CSV (one header row, one time axis for all columns): ``time`` [s], ``acc_x, acc_y, acc_z`` [m/s², specific
force], ``gyro_x, gyro_y, gyro_z`` [rad/s], and optionally ``speed`` [m/s] and/or ``lat, lon`` [°]. GPS cells may
be empty between fixes; when a GPS column is filled on every row (a logger that holds the last fix), only the
rows where the value changes are kept as fixes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from estimators.app.logs import read_header
from estimators.app.timestamps import repair_times

__all__ = ["CSV_COLUMNS", "RawImuLog", "read_phone_log", "read_phyphox", "read_raw_csv"]

#: Generic CSV: required IMU columns, then the optional GPS ones.
CSV_COLUMNS = {
    "required": ("time", "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"),
    "optional": ("speed", "lat", "lon"),
}
_PHYPHOX_FILES = {"acc": "Accelerometer.csv", "gyro": "Gyroscope.csv", "gps": "Location.csv"}


@dataclass(frozen=True, eq=False)
class RawImuLog:
    """A raw IMU log in phone axes (see the module docstring for conventions).

    Attributes
    ----------
    source : str
        Path it was read from.
    kind : str
        ``"phyphox"`` or ``"csv"``.
    acc_time, acc : ndarray
        Accelerometer sample times (N,) [s] and specific force (N, 3) [m/s²], phone x, y, z.
    gyro_time, gyro : ndarray
        Gyroscope sample times (M,) [s] and angular rate (M, 3) [rad/s], phone x, y, z.
    gps_time : ndarray
        GPS fix times (K,) [s] (empty without GPS).
    gps_speed : ndarray or None
        Doppler speed per fix [m/s], NaN where unknown; None when the log has no speed column.
    gps_lat, gps_lon : ndarray or None
        Position per fix [°]; None when the log has none.
    notes : tuple of str
        What the reader did (ignored files, unit conversions, dropped rows).
    """

    source: str
    kind: str
    acc_time: np.ndarray
    acc: np.ndarray
    gyro_time: np.ndarray
    gyro: np.ndarray
    gps_time: np.ndarray
    gps_speed: np.ndarray | None = None
    gps_lat: np.ndarray | None = None
    gps_lon: np.ndarray | None = None
    notes: tuple[str, ...] = field(default=())

    @property
    def has_gps(self) -> bool:
        return self.gps_time.size > 0


def _table(path: Path) -> tuple[list[str], np.ndarray, list[str]]:
    """Header names, the float table (empty cells NaN) and notes of a delimited text file."""
    names, delim = read_header(path)
    notes: list[str] = []
    text = path.read_text(encoding="utf-8-sig", errors="replace").splitlines()
    rows = [line for line in text[1:] if line.strip() and not line.lstrip().startswith("#")]
    if delim == ";" and any("," in r for r in rows[:50]):
        rows = [r.replace(",", ".") for r in rows]
        notes.append(f"{path.name}: semicolon-separated with decimal commas, converted")
    if not rows:
        raise ValueError(f"{path} has a header but no data rows")
    try:
        data = np.genfromtxt(rows, delimiter=delim, dtype=np.float64, filling_values=np.nan, ndmin=2)
    except ValueError as exc:
        raise ValueError(f"{path}: cannot read the table as numbers ({str(exc).splitlines()[0]})") from None
    if data.shape[1] != len(names):
        raise ValueError(
            f"{path}: rows have {data.shape[1]} fields but the header names {len(names)} columns"
        )
    return names, data, notes


def _vector_file(path: Path, unit_words: tuple[str, ...], what: str) -> tuple[np.ndarray, np.ndarray, list]:
    names, data, notes = _table(path)
    if data.shape[1] < 4:
        raise ValueError(f"{path}: expected 4 columns (time, x, y, z) for the {what}, got {names}")
    units = " ".join(names[1:4]).lower()
    scale = 1.0
    if what == "gyroscope" and ("deg" in units or "°" in units):
        scale = np.pi / 180.0
        notes.append(f"{path.name}: rates in deg/s, converted to rad/s")
    elif not any(u in units for u in unit_words):
        raise ValueError(
            f"{path}: the {what} columns {names[1:4]} do not state the unit {unit_words[0]}; export SI units"
        )
    ok = np.all(np.isfinite(data[:, :4]), axis=1)
    if not ok.all():
        notes.append(f"{path.name}: {int((~ok).sum())} row(s) with empty cells dropped")
    t, xyz = data[ok, 0], data[ok, 1:4] * scale
    if t.size < 2:
        raise ValueError(f"{path}: fewer than 2 complete {what} rows")
    t, xyz, fixed = repair_times(t, xyz, source=path.name, what=what)
    return t, xyz, notes + fixed


def _column(names: list[str], prefix: str) -> int | None:
    low = [n.lower() for n in names]
    for i, n in enumerate(low):
        if n.startswith(prefix):
            return i
    return None


def read_phyphox(folder: str | os.PathLike[str]) -> RawImuLog:
    """Read a phyphox CSV export folder (see the module docstring).

    Raises
    ------
    FileNotFoundError
        If ``folder`` is not a directory.
    ValueError
        One line naming the problem: no accelerometer or gyroscope file, wrong units, time that jumps back
        (:func:`~estimators.app.timestamps.repair_times` repairs the small slips), a
        Location file without latitude/longitude/velocity columns.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"phyphox folder {folder} does not exist")
    present = sorted(p.name for p in folder.iterdir())
    for key, what in (("acc", "accelerometer"), ("gyro", "gyroscope")):
        if not (folder / _PHYPHOX_FILES[key]).is_file():
            raise ValueError(
                f"{folder}: no {_PHYPHOX_FILES[key]} — the converter needs the {what} (pitch and roll come from "
                f"the gyroscope, heave from the accelerometer with gravity); the folder has {present}"
            )
    t_a, acc, notes = _vector_file(folder / _PHYPHOX_FILES["acc"], ("m/s^2", "m/s²", "m/s2"), "accelerometer")
    t_g, gyro, n2 = _vector_file(folder / _PHYPHOX_FILES["gyro"], ("rad/s",), "gyroscope")
    notes += n2
    if (folder / "Linear Accelerometer.csv").is_file():
        notes.append("Linear Accelerometer.csv ignored: gravity is removed from the raw specific force")
    gps_t = np.empty(0)
    speed = lat = lon = None
    loc = folder / _PHYPHOX_FILES["gps"]
    if loc.is_file():
        names, data, n3 = _table(loc)
        notes += n3
        cols = {k: _column(names, k) for k in ("time", "latitude", "longitude", "velocity")}
        if cols["time"] is None:
            raise ValueError(f"{loc}: no 'Time (s)' column; the header is {names}")
        ok = np.isfinite(data[:, cols["time"]])
        gps_t, data, fixed = repair_times(data[ok, cols["time"]], data[ok], source=loc.name, what="GPS")
        notes += fixed
        if cols["velocity"] is not None:
            speed = data[:, cols["velocity"]].copy()
            speed[~(speed >= 0.0)] = np.nan  # phyphox writes -1 for "unknown"
        if cols["latitude"] is not None and cols["longitude"] is not None:
            lat, lon = data[:, cols["latitude"]], data[:, cols["longitude"]]
    else:
        notes.append("no Location.csv: no GPS (speed must then come from elsewhere)")
    return RawImuLog(str(folder), "phyphox", t_a, acc, t_g, gyro, gps_t, speed, lat, lon, tuple(notes))


def _fixes(t: np.ndarray, cols: dict[str, np.ndarray], notes: list[str]) -> tuple[np.ndarray, dict]:
    """GPS fixes from per-row GPS columns: rows with a finite value; held values of a dense column dropped."""
    have = np.logical_or.reduce([np.isfinite(c) for c in cols.values()])
    idx = np.flatnonzero(have)
    if idx.size and idx.size > 0.9 * t.size:
        stacked = np.column_stack([cols[k][idx] for k in cols])
        changed = np.concatenate([[True], np.any(np.diff(stacked, axis=0) != 0.0, axis=1)])
        notes.append(
            f"GPS columns are filled on every row: {int((~changed).sum())} held (repeated) value(s) dropped, "
            f"{int(changed.sum())} fixes kept"
        )
        idx = idx[changed]
    return t[idx], {k: c[idx] for k, c in cols.items()}


def read_raw_csv(path: str | os.PathLike[str]) -> RawImuLog:
    """Read a generic raw IMU CSV (columns in :data:`CSV_COLUMNS`, see the module docstring).

    Rows whose IMU cells are empty are dropped (the time gap they leave is cut by the converter).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"log file {path} does not exist")
    names, data, notes = _table(path)
    missing = [c for c in CSV_COLUMNS["required"] if c not in names]
    if missing:
        raise ValueError(
            f"{path}: missing column(s) {missing}; a raw IMU log needs {list(CSV_COLUMNS['required'])} "
            f"(optional {list(CSV_COLUMNS['optional'])}); the file has {names}"
        )
    col = {
        n: data[:, names.index(n)] for n in names if n in CSV_COLUMNS["required"] + CSV_COLUMNS["optional"]
    }
    imu = np.column_stack([col[c] for c in CSV_COLUMNS["required"]])
    ok = np.all(np.isfinite(imu), axis=1)
    if not ok.all():
        notes.append(f"{int((~ok).sum())} row(s) with empty IMU cells dropped")
    t = col["time"]
    if int(ok.sum()) < 2:
        raise ValueError(f"{path}: fewer than 2 complete IMU rows")
    t_imu, imu_rows, fixed = repair_times(t[ok], imu[ok, 1:7], source=path.name, what="IMU")
    notes += fixed
    gps_cols = {k: col[k] for k in CSV_COLUMNS["optional"] if k in col}
    if ("lat" in gps_cols) != ("lon" in gps_cols):
        raise ValueError(
            f"{path}: GPS position needs both 'lat' and 'lon' columns [°], got {sorted(gps_cols)}"
        )
    gps_t, fixes = _fixes(t, gps_cols, notes) if gps_cols else (np.empty(0), {})
    if gps_t.size:
        keys = list(fixes)
        gps_t, stacked, fixed = repair_times(
            gps_t, np.column_stack([fixes[k] for k in keys]), source=path.name, what="GPS"
        )
        fixes = {k: stacked[:, i] for i, k in enumerate(keys)}
        notes += fixed
    speed = fixes.get("speed")
    return RawImuLog(
        str(path),
        "csv",
        t_imu,
        imu_rows[:, :3],
        t_imu,
        imu_rows[:, 3:],
        gps_t,
        None if speed is None else np.where(speed >= 0.0, speed, np.nan),
        fixes.get("lat"),
        fixes.get("lon"),
        tuple(notes),
    )


def read_phone_log(path: str | os.PathLike[str]) -> RawImuLog:
    """A phyphox folder (a directory) or a generic raw CSV (a file)."""
    p = Path(path)
    if p.is_dir():
        return read_phyphox(p)
    if p.is_file():
        return read_raw_csv(p)
    raise FileNotFoundError(f"phone log {p} does not exist (expected a phyphox folder or a CSV file)")
