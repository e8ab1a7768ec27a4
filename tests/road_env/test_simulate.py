"""Batch simulation: vectorised records equal a plain per-record loop, statistics match the frequency domain."""

from __future__ import annotations

import numpy as np
import pytest

from road_env.simulate import initial_state, simulate
from road_env.spectral import channel_rms
from road_env.vehicle import build_model, discretize, state_space


def test_shapes_and_determinism():
    a = simulate("full", n_records=3, duration_s=2.0, seed=7, channels=("heave_acc", "pitch_acc", "speed"))
    b = simulate("full", n_records=3, duration_s=2.0, seed=7, channels=("heave_acc", "pitch_acc", "speed"))
    c = simulate("full", n_records=3, duration_s=2.0, seed=8, channels=("heave_acc", "pitch_acc", "speed"))
    assert a.channels.shape == (3, 200, 3) and a.road.shape == (3, 200, 4) and a.time.shape == (200,)
    np.testing.assert_array_equal(a.channels, b.channels)
    assert not np.allclose(a.road, c.road)
    assert np.all(a.channels[..., 2] == pytest.approx(60 / 3.6))
    assert len({tuple(r[:, 0].round(12)) for r in a.road}) == 3  # each record its own road


def test_vectorised_batch_equals_per_record_loop():
    res = simulate(
        "full",
        n_records=4,
        duration_s=3.0,
        seed=1,
        channels=("heave_acc", "roll_acc", "wheel_acc_RR"),
        speed_kmh=(30, 50, 70, 90),
        road_class=("A", "B", "C", "D"),
        return_states=True,
    )
    model = build_model("full")
    dss = discretize(state_space(model, res.channel_names), res.dt)
    for r in range(4):
        q = res.road[r]
        x = initial_state(model, q[0])
        loop = []
        for k in range(q.shape[0] - 1):
            loop.append(x)
            x = dss.step(x, q[k], q[k + 1])
        loop = np.array(loop)
        peak = np.abs(loop).max(axis=0)  # the batch solution is not stepped: agree to 1e-12 of each peak
        assert (np.abs(res.states[r, :-1] - loop) / peak).max() < 1e-12
        slope = np.diff(q, axis=0) / res.dt
        y = dss.output(loop, q[:-1], np.concatenate([slope[:1], slope[:-1]]))
        assert (np.abs(res.clean[r, :-1] - y) / np.abs(y).max(axis=0)).max() < 1e-12
    np.testing.assert_allclose(res.distance[:, -1], np.array([30, 50, 70, 90]) / 3.6 * res.time[-1])


def test_rear_road_is_front_road_delayed_by_wheelbase_over_speed():
    model = build_model("full")
    steps = 13
    v = model.wheelbase / (steps * 0.01)  # wheelbase / v is exactly 13 samples
    res = simulate("full", speed_kmh=v * 3.6, duration_s=2.0, seed=3)
    np.testing.assert_allclose(res.road[0, steps:, 2], res.road[0, :-steps, 0], atol=1e-12)  # LR = LF delayed
    np.testing.assert_allclose(res.road[0, steps:, 3], res.road[0, :-steps, 1], atol=1e-12)  # RR = RF delayed
    assert not np.allclose(res.road[0, :, 0], res.road[0, :, 1])  # left and right differ


@pytest.mark.parametrize(
    ("model", "channels"),
    [
        ("full", ("heave_acc", "pitch_acc", "roll_acc", "susp_defl_LF")),
        ("half", ("heave_acc", "pitch_acc")),
        ("quarter", ("heave_acc",)),
    ],
)
def test_simulated_rms_matches_frequency_domain(model, channels):
    """Time-domain batch simulation vs the independent spectral integral ∫ H S_q Hᴴ df."""
    res = simulate(model, n_records=64, duration_s=40.0, seed=11, channels=channels, road_class="C")
    settled = res.clean[:, 300:]  # drop the start-up transient
    measured = np.sqrt((settled**2).mean(axis=(0, 1)))
    expected = channel_rms(build_model(model), channels, 256e-6, 60 / 3.6)
    np.testing.assert_allclose(measured, expected, rtol=0.05)


def test_sensor_noise_is_the_stated_fraction_of_channel_rms():
    res = simulate("full", n_records=8, duration_s=20.0, seed=2, sensor_noise=0.05, road_class="B")
    expected = 0.05 * channel_rms(build_model("full"), ("heave_acc", "pitch_acc"), 64e-6, 60 / 3.6)
    np.testing.assert_allclose(res.noise_std[0], expected)
    measured = (res.channels - res.clean).std(axis=(0, 1))
    np.testing.assert_allclose(measured, expected, rtol=0.03)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, r"dt must be in \[0.0001, 0.1\] s, got 0"),
        ({"dt": -0.01}, r"dt must be in \[0.0001, 0.1\] s"),
        ({"speed_kmh": 0.0}, r"speed_kmh must be in \[1, 250\] km/h, got 0"),
        ({"duration_s": -1.0}, r"duration_s must be in \(0, 3600\] s, got -1"),
        ({"road_class": "Z"}, r"'Z'.*A.*H"),
        ({"model": "bus"}, r"unknown model 'bus'; valid models"),
        ({"channels": ("heave_acc", "yaw")}, r"unknown sensor channel\(s\) \['yaw'\]"),
        ({"sensor_noise": -0.1}, r"sensor_noise must be in \[0, 1\] fraction of channel RMS"),
        ({"n_records": 0}, r"n_records must be an integer >= 1"),
        (
            {"n_records": 2, "speed_kmh": (50, 60, 70)},
            r"speed_kmh needs one value or n_records=2 values, got 3",
        ),
        ({"band": (2.0, 1.0)}, r"band"),
    ],
)
def test_bad_input_is_rejected(kwargs, match):
    kwargs = {"duration_s": 1.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        simulate(**kwargs)


def test_wheel_roads_follow_iso_psd_coherence_and_variance():
    """The road actually driven in simulate() (synthesised at the wheel samples): ISO PSD per octave within
    ±10 %, variance = PSD integral, left/right magnitude-squared coherence γ², at 60 km/h (dx = v·dt)."""
    from scipy.signal import csd, welch

    from road_env.road import coherence, estimate_psd, iso_psd
    from road_env.road.iso8608 import psd_integral

    res = simulate("full", n_records=96, duration_s=60.0, seed=21, road_class="C")
    dx = res.speed[0] * res.dt
    left = res.road[..., 0]
    n, G = estimate_psd(left, dx, nperseg=1024)
    for lo in (0.044, 0.088, 0.176, 0.352, 0.704, 1.408):  # octaves resolved by 1024-sample Hann segments
        sel = (n >= lo) & (n < 2 * lo)
        assert G[sel].mean() / iso_psd(n[sel], "C").mean() == pytest.approx(1.0, abs=0.10), lo
    assert left.var() == pytest.approx(float(psd_integral(0.011, 2.83, 256e-6, 2.0)), rel=0.08)
    kw = {"fs": 1 / dx, "nperseg": 1024, "axis": -1}
    f, sxy = csd(res.road[..., 0], res.road[..., 1], **kw)  # spectra pooled over records, then the MSC
    c = np.abs(sxy.mean(0)) ** 2 / (
        welch(res.road[..., 0], **kw)[1].mean(0) * welch(res.road[..., 1], **kw)[1].mean(0)
    )
    for lo, hi in ((0.05, 0.1), (0.1, 0.2), (0.2, 0.4), (0.4, 0.8)):
        sel = (f >= lo) & (f < hi)
        assert c[sel].mean() == pytest.approx((coherence(f[sel], 1.22) ** 2).mean(), abs=0.05), (lo, hi)
