"""Timing slips of real phone exports (``estimators.app.timestamps``): repaired where they can be, with a note,
refused in one line where they cannot; and a phyphox drive with such slips converts like the clean one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from estimators.app.phone import convert_phone_log
from estimators.app.phone_io import read_phone_log
from estimators.app.timestamps import repair_times

from .test_phone import _write_phyphox, check_channels, synthetic_log

DT = 0.01


def _series(n=50):
    t = np.arange(n) * DT
    return t, np.column_stack([np.sin(t), np.cos(t)])


def test_increasing_times_are_left_alone():
    t, v = _series()
    t2, v2, notes = repair_times(t, v, source="a.csv", what="IMU")
    assert notes == [] and np.array_equal(t2, t) and np.array_equal(v2, v)


def test_an_exact_duplicate_row_is_dropped():
    t, v = _series()
    t_d, v_d = np.insert(t, 10, t[9]), np.insert(v, 10, v[9], axis=0)
    t2, v2, notes = repair_times(t_d, v_d, source="a.csv", what="IMU")
    assert np.array_equal(t2, t) and np.array_equal(v2, v)
    assert notes == ["a.csv: 1 exact duplicate IMU row(s) dropped"]


def test_a_late_stamp_is_spread_into_the_gap_after_it():
    t, v = _series()
    late = t.copy()
    late[20] = late[19]  # sample 20 carries sample 19's time; the gap to sample 21 is two intervals
    t2, v2, notes = repair_times(late, v, source="a.csv", what="IMU")
    np.testing.assert_allclose(t2, t, atol=1e-12)
    assert np.array_equal(v2, v)
    assert "spread" in notes[0] and "1 IMU sample" in notes[0]


def test_an_extra_sample_at_a_taken_time_is_merged_into_it():
    t, v = _series()
    t_x = np.insert(t, 10, t[9])
    v_x = np.insert(v, 10, v[9] + 1.0, axis=0)  # another value at the same time, no gap after it
    t2, v2, notes = repair_times(t_x, v_x, source="a.csv", what="IMU")
    assert np.array_equal(t2, t)
    np.testing.assert_allclose(v2[9], v[9] + 0.5)
    np.testing.assert_array_equal(np.delete(v2, 9, axis=0), np.delete(v, 9, axis=0))
    assert "merged" in notes[0]


def test_merging_keeps_the_finite_values_of_gps_fixes():
    t = np.array([0.0, 1.0, 1.0, 2.0, 3.0, 4.0])
    v = np.array([[1.0], [np.nan], [3.0], [4.0], [5.0], [6.0]])
    _, v2, _ = repair_times(t, v, source="Location.csv", what="GPS")
    assert v2[1, 0] == 3.0


def test_jitter_is_put_in_time_order():
    t, v = _series()
    j = t.copy()
    j[30] = t[29] - 0.4 * DT  # stamped slightly before the previous sample
    t2, v2, notes = repair_times(j, v, source="a.csv", what="IMU")
    assert np.all(np.diff(t2) > 0)
    assert t2[29] == j[30] and np.array_equal(v2[29], v[30]) and np.array_equal(v2[30], v[29])
    assert "jitter" in notes[0]


def test_time_running_backwards_over_a_span_is_refused():
    t, v = _series()
    back = t.copy()
    back[30:] -= 10 * DT
    with pytest.raises(ValueError, match=r"a\.csv: IMU time runs backwards by 0\.09 s at data row 31 \("):
        repair_times(back, v, source="a.csv", what="IMU")


def test_a_second_recording_appended_is_refused_as_such():
    t, v = _series()
    twice = np.concatenate([t, t])
    with pytest.raises(ValueError, match=r"time restarts at data row 51 .* two recordings in one file"):
        repair_times(twice, np.vstack([v, v]), source="a.csv", what="IMU")


def test_time_that_never_increases_is_refused():
    with pytest.raises(ValueError, match="never increases"):
        repair_times(np.zeros(5), np.ones((5, 2)), source="a.csv", what="IMU")


def test_a_phyphox_drive_with_timing_slips_converts_like_the_clean_one(tmp_path):
    clean = synthetic_log(duration=150.0)
    acc_t, acc = clean.acc_time.copy(), clean.acc.copy()
    # three rows written twice, two late stamps, one jittered stamp
    for k in (2000, 7000, 11000):
        acc_t, acc = np.insert(acc_t, k, acc_t[k - 1]), np.insert(acc, k, acc[k - 1], axis=0)
    acc_t[4001] = acc_t[4000]
    acc_t[9001] = acc_t[9000]
    acc_t[12001] = acc_t[12000] - 0.3 * 0.01004
    gyr_t = clean.gyro_time.copy()
    gyr_t[5001] = gyr_t[5000]
    gps_t = np.insert(clean.gps_time, 3, clean.gps_time[2])
    slipped = dataclasses.replace(
        clean,
        acc_time=acc_t,
        acc=acc,
        gyro_time=gyr_t,
        gps_time=gps_t,
        gps_speed=np.insert(clean.gps_speed, 3, clean.gps_speed[2]),
        gps_lat=np.insert(clean.gps_lat, 3, clean.gps_lat[2]),
        gps_lon=np.insert(clean.gps_lon, 3, clean.gps_lon[2]),
    )
    folder = _write_phyphox(tmp_path / "drive", slipped)
    raw = read_phone_log(folder)
    notes = " ".join(raw.notes)
    assert "3 exact duplicate accelerometer row(s) dropped" in notes
    assert "2 accelerometer sample(s) sharing a time" in notes and "jitter" in notes
    assert "1 gyroscope sample(s) sharing a time" in notes
    assert "1 exact duplicate GPS row(s) dropped" in notes
    assert raw.acc_time.size == clean.acc_time.size and np.all(np.diff(raw.acc_time) > 0)
    converted = convert_phone_log(folder)
    check_channels(converted.longest)
    assert any("exact duplicate" in n for n in converted.diagnostics["notes"])
