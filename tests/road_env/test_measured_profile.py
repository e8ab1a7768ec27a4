"""Measured road profiles: reading files, the coherent right track, and driving them in simulate and the envs."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy.signal import csd, welch

import road_env  # noqa: F401  (registers the ids)
from road_env.road import RoadProfile, coherence
from road_env.road.measured import coherent_right_track
from road_env.simulate import simulate
from road_env.vehicle import build_model

PROFILE = Path(__file__).resolve().parents[1] / "data" / "profile_1.txt"  # MIT, see profile_1.SOURCE.md


def test_from_file_reads_the_measured_profile():
    raw = np.loadtxt(PROFILE)
    p = RoadProfile.from_file(PROFILE)
    assert p.n_tracks == 1 and p.dx == pytest.approx(0.25) and p.start == 478.0
    assert p.length == pytest.approx(544.0) and p.elevation.shape == (1, raw.shape[0])
    np.testing.assert_array_equal(p.elevation[0], raw[:, 1])
    assert p.road_class is None and p.gd_n0 is None
    np.testing.assert_allclose(p.elevation_at(raw[10, 0] + 0.125), raw[10:12, 1].mean(), rtol=1e-15)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("0 1\n1 2 3\n", "expected two columns"),
        ("0 1\n1 2\n3 4\n", "equal steps"),
        ("0 1\n1 x\n", "expected two numbers"),
        ("0 1\n", "at least 2 rows"),
        ("1 1\n0 2\n", "equal steps"),
        ("0 1\n1 nan\n", "NaN or inf"),
    ],
)
def test_bad_profile_files_are_rejected(tmp_path, text, match):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        RoadProfile.from_file(path)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "0 1\n1 2\n3 4\n",
            r"bad\.txt:2: .*the distance 1 m follows 0 m \(a step of 1 m against a mean of 1\.5 m\)",
        ),
        ("0 1\n1 nan\n", r"bad\.txt:2: not a finite number"),
        ("# profile\nd e\n0 1\n-0.25 2\n", r"bad\.txt:4: .*the distance -0\.25 m follows 0 m"),
    ],
)
def test_profile_errors_name_the_line_and_plain_numbers(tmp_path, text, match):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as exc:
        RoadProfile.from_file(path)
    assert "np.float64" not in str(exc.value)


@pytest.mark.parametrize(
    ("header", "factor"),
    [
        ("distance_m,elevation_mm", 1e-3),
        ("Distance (m);Elevation (mm)", 1e-3),
        ("x [m] z [cm]", 1e-2),
        ("", 1.0),
    ],
)
def test_a_unit_named_in_the_header_is_converted(tmp_path, header, factor):
    raw = np.loadtxt(PROFILE)[:200]
    sep = ";" if ";" in header else ("," if "," in header else " ")
    path = tmp_path / "p.csv"
    path.write_text(header + "\n" + "\n".join(f"{d:.4f}{sep}{e * 1000:.4f}" for d, e in raw) + "\n")
    p = RoadProfile.from_file(path)
    np.testing.assert_allclose(p.elevation[0], raw[:, 1] * 1000 * factor, rtol=1e-12)
    assert p.dx == pytest.approx(0.25)


def test_distances_printed_to_a_few_decimals_are_uniform_when_rounding_explains_the_steps(tmp_path):
    d = np.arange(300) / 3.0  # a 1/3 m grid printed to 3 decimals: steps 0.333 / 0.334
    path = tmp_path / "third.txt"
    path.write_text("\n".join(f"{x:.3f} {0.001 * np.sin(x):.6f}" for x in d) + "\n")
    p = RoadProfile.from_file(path)
    assert p.dx == pytest.approx(1 / 3, rel=1e-4)
    d[150] += 0.01  # a real misplaced sample, 10 printed units off
    path.write_text("\n".join(f"{x:.3f} 0.0" for x in d) + "\n")
    with pytest.raises(ValueError, match=r"third\.txt:151: distances must increase in equal steps"):
        RoadProfile.from_file(path)


def test_missing_file_header_comments_and_csv(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        RoadProfile.from_file(tmp_path / "none.txt")
    path = tmp_path / "p.csv"
    path.write_text("distance_m,elevation_m\n# a comment\n10.0, 0.001\n10.5, 0.002\n11.0,0.0015\n")
    p = RoadProfile.from_file(path)
    assert p.start == 10.0 and p.dx == 0.5
    np.testing.assert_array_equal(p.elevation[0], [0.001, 0.002, 0.0015])
    with pytest.raises(ValueError, match="road_profile must be None, a RoadProfile or the path"):
        simulate(road_profile=3, duration_s=1.0)


def test_right_track_has_the_left_spectrum_and_the_isotropic_coherence():
    """Pooled over 200 right tracks synthesised for the measured left one: the right track's PSD follows the
    left's per octave (±10 %, Welch at 128 m segments) and the magnitude-squared coherence follows γ²
    (±0.05)."""
    p = RoadProfile.from_file(PROFILE)
    left = p.elevation[0]
    right = coherent_right_track(left, p.dx, 1.22, np.random.default_rng(4), n_records=200)
    kw = {"fs": 1 / p.dx, "nperseg": 512, "axis": -1, "detrend": "linear"}
    f, s_ll = welch(left, **kw)
    _, s_rr = welch(right, **kw)
    _, s_lr = csd(np.broadcast_to(left, right.shape), right, **kw)
    s_rr, s_lr = s_rr.mean(0), s_lr.mean(0)
    msc = np.abs(s_lr) ** 2 / (s_ll * s_rr)
    for lo in (0.0625, 0.125, 0.25, 0.5, 1.0):
        sel = (f >= lo) & (f < 2 * lo)
        assert s_rr[sel].sum() / s_ll[sel].sum() == pytest.approx(1.0, abs=0.10), lo
        assert msc[sel].mean() == pytest.approx((coherence(f[sel], 1.22) ** 2).mean(), abs=0.05), lo
    # the grade and the longest waves are shared; the tracks differ by centimetres, not by the trend
    assert np.abs(right - left).max() < 0.1 and np.abs(right.mean(1) - left.mean()).max() < 0.02


def test_simulate_drives_the_profile_at_the_wheels():
    """The road under each wheel is the file read at the wheel positions (rear axle at the first sample at
    t = 0): checked against np.interp on the raw columns; the right track is a coherent synthesis."""
    raw = np.loadtxt(PROFILE)
    wb = build_model("full").wheelbase
    res = simulate("full", road_profile=PROFILE, speed_kmh=(50.0, 70.0), duration_s=10.0, n_records=2, seed=1)
    for r, v in enumerate((50 / 3.6, 70 / 3.6)):
        s = raw[0, 0] + wb + v * res.time
        np.testing.assert_allclose(res.road[r, :, 0], np.interp(s, raw[:, 0], raw[:, 1]), rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.road[r, :, 2], np.interp(s - wb, raw[:, 0], raw[:, 1]), atol=1e-12)
        assert 0 < np.std(res.road[r, :, 1] - res.road[r, :, 0]) < 0.05  # a right track of its own
    assert res.road_class == ("A", "A") and res.gd_n0[0] == pytest.approx(1.56e-5, rel=0.01)
    half = simulate("half", road_profile=PROFILE, duration_s=5.0, seed=1)
    np.testing.assert_array_equal(half.road[0, :, 0], simulate("full", road_profile=PROFILE, duration_s=5.0,
                                                             seed=1).road[0, :, 0])  # fmt: skip
    with pytest.raises(ValueError, match="544 m long, but"):
        simulate(road_profile=PROFILE, duration_s=40.0, speed_kmh=60.0)


def test_env_reset_equals_simulate_and_vector_equals_single_on_a_profile():
    kw = {"road_profile": str(PROFILE), "sensor_noise": 0.05, "duration_s": 2.0}
    env = gym.make("road_env/FullCar-v0", **kw)
    obs, info = env.reset(seed=3)
    res = simulate("full", road_profile=PROFILE, sensor_noise=0.05, duration_s=2.0, seed=3)
    np.testing.assert_array_equal(info["road"], res.road[0, 0])
    O = [obs]
    for _ in range(199):
        O.append(env.step(0)[0])
    np.testing.assert_allclose(np.array(O), res.channels[0], rtol=0, atol=2e-7 * np.abs(res.channels).max())
    assert info["road_class"] == "A"
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=3, speed_kmh=(40.0, 80.0), **kw)
    vobs, vinfo = vec.reset(seed=10)
    for i in range(3):
        single = gym.make("road_env/FullCar-v0", speed_kmh=(40.0, 80.0), **kw)
        o, inf = single.reset(seed=10 + i)
        np.testing.assert_array_equal(vinfo["road"][i], inf["road"])
        np.testing.assert_allclose(vobs[i], o, rtol=1e-6)
    with pytest.raises(ValueError, match="road_class does not apply"):
        env.reset(options={"road_class": "C"})
    with pytest.raises(ValueError, match="544 m long, but an episode"):
        gym.make("road_env/FullCar-v0", road_profile=str(PROFILE), duration_s=60.0)
