"""The two-track wheelbase preview (``preview="wheelbase"``): the buffer equals the true road at its distances
behind the front axle (and the rear wheel's road at the far end), the estimator's own outputs at the right
distances (the right track from the mirrored sensors), vector ≡ single, and the bad-input messages."""

import gymnasium as gym
import numpy as np
import pytest

import road_env  # noqa: F401  (registers the environments)
from estimators.defaults import select_default
from estimators.streaming import (
    RoadEstimateObservation,
    RoadEstimateVectorObservation,
    TrueRoadObservation,
    TrueRoadVectorObservation,
)
from estimators.streaming.preview import mirror_channel

SENSORS = ("heave_acc", "roll_acc", "pitch_acc")
N = 16


def _env(**kw):
    return gym.make("road_env/FullCar-v0", control="active", sensors=SENSORS, **kw)


def _history_at(series, k, back_steps):
    """Value of a per-step series at fractional time k − back_steps (linear), clamped at the start."""
    t = np.arange(len(series))
    return np.interp(k - back_steps, t, series)


@pytest.mark.parametrize("speed_kmh", [30.0, 60.0, 100.0])
def test_true_preview_is_the_road_at_its_distances(speed_kmh):
    w = TrueRoadObservation(_env(speed_kmh=speed_kmh, duration_s=2.0), preview="wheelbase")
    n_obs = len(SENSORS)
    o, _ = w.reset(seed=3)
    ep = w.unwrapped.episode
    v, dt, L = ep.speed, ep.dt, ep.wheelbase
    assert o.shape == (n_obs + 2 * N + 2,) and o[-1] == pytest.approx(v) and o[-2] == 0.0
    d = L * (N - 1 - np.arange(N)) / (N - 1)  # distance behind the front axle, oldest first
    a = np.zeros(4, np.float32)
    rms = ep.q.std()
    for k in range(1, 150):
        o, *_, _info = w.step(a)
        if k * v * dt < L + 0.5:  # the history must first cover the wheelbase
            continue
        for track, col in ((0, 0), (1, 1)):
            h = o[n_obs + track * N : n_obs + (track + 1) * N]
            ref = _history_at(ep.q[:, col], k, d / (v * dt))
            np.testing.assert_allclose(h, ref.astype(np.float32), rtol=0, atol=1e-7)
            # the far end lies under the rear wheel now (the synthesis delays the road exactly; linear
            # interpolation of the front samples differs from it by a small fraction of the road RMS)
            assert abs(h[0] - ep.q[k, col + 2]) < 0.08 * rms
            assert h[-1] == pytest.approx(ep.q[k, col], abs=1e-7)


def test_estimated_preview_equals_the_estimator_outputs():
    est = select_default(SENSORS, lag="shortest")
    assert est.lag_s == 0.0
    w = RoadEstimateObservation(_env(speed_kmh=60.0, duration_s=14.0), est, preview="wheelbase")
    o, _ = w.reset(seed=8)
    obs, feats = [o[:3]], [o[3:]]
    for _ in range(1350):
        o, *_ = w.step(np.zeros(4, np.float32))  # the estimator was trained on the passive car
        obs.append(o[:3])
        feats.append(o[3:])
    u = np.array(obs, np.float64)
    mirrored = u * np.array([1.0, -1.0, 1.0])  # roll negated: the car seen from the other side
    est_l, est_r = est.predict(u), est.predict(mirrored)  # offline, aligned with the input (lag 0)
    ep = w.unwrapped.episode
    back = (ep.wheelbase * (N - 1 - np.arange(N)) / (N - 1)) / (ep.speed * ep.dt)
    valid = np.flatnonzero(np.isfinite(est_l) & np.isfinite(est_r))
    assert valid.size > 100
    for k in valid[valid > valid[0] + 20][::37]:
        f = np.array(feats[k])
        np.testing.assert_allclose(f[:N], _history_at(est_l, k, back), rtol=0, atol=2e-6)
        np.testing.assert_allclose(f[N : 2 * N], _history_at(est_r, k, back), rtol=0, atol=2e-6)
    # the mirrored estimate follows the right track better than the left estimate does (high-passed, as the
    # estimators are scored: the 30 m band)
    q = ep.q[: len(u)]
    sl = slice(valid[0], None)

    def err(e, col):
        x = e[sl] - q[sl, col]
        return np.std(x - np.convolve(x, np.ones(50) / 50, mode="same"))

    assert err(est_r, 1) < err(est_l, 1) and err(est_l, 0) < err(est_r, 0)


@pytest.mark.parametrize("oracle", [True, False])
def test_vector_preview_equals_single(oracle):
    kw = dict(speed_kmh=(40.0, 90.0), duration_s=0.6, road_class="C")
    n = 3
    vec = gym.make_vec("road_env/FullCar-v0", num_envs=n, vectorization_mode="vector_entry_point",
                       control="active", sensors=SENSORS, **kw)  # fmt: skip
    est = None if oracle else select_default(SENSORS, lag="shortest")
    if oracle:
        vw = TrueRoadVectorObservation(vec, preview="wheelbase")
        singles = [TrueRoadObservation(_env(**kw), preview="wheelbase") for _ in range(n)]
    else:
        vw = RoadEstimateVectorObservation(vec, est, preview="wheelbase")
        singles = [RoadEstimateObservation(_env(**kw), est, preview="wheelbase") for _ in range(n)]
    ov, _ = vw.reset(seed=20)
    os_ = [s.reset(seed=20 + i)[0] for i, s in enumerate(singles)]
    np.testing.assert_allclose(ov, np.array(os_), rtol=1e-6, atol=1e-7)
    rng = np.random.default_rng(1)
    for _ in range(130):  # 60 steps per episode: two autoresets
        a = rng.uniform(-1, 1, (n, 4)).astype(np.float32)
        ov, *_ = vw.step(a)
        out = []
        for i, s in enumerate(singles):  # next-step autoreset, as the vector env
            if getattr(s, "_done", False):
                o, _ = s.reset()
                s._done = False
            else:
                o, _, term, trunc, _ = s.step(a[i])
                s._done = term or trunc
            out.append(o)
        np.testing.assert_allclose(ov, np.array(out), rtol=1e-5, atol=1e-6)


def test_mirror_channels():
    assert mirror_channel("roll_acc") == ("roll_acc", -1.0)
    assert mirror_channel("body_acc_LF") == ("body_acc_RF", 1.0)
    assert mirror_channel("heave_acc") == ("heave_acc", 1.0)


def test_two_sensor_preview_reads_one_estimate_for_both_tracks():
    env = gym.make(
        "road_env/FullCar-v0", control="active", sensors=("heave_acc", "pitch_acc"), duration_s=1.0
    )
    w = RoadEstimateObservation(env, preview="wheelbase")
    w.reset(seed=0)
    for _ in range(50):
        o, *_ = w.step(np.zeros(4, np.float32))
    np.testing.assert_array_equal(o[2 : 2 + N], o[2 + N : 2 + 2 * N])


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (
            lambda: TrueRoadObservation(_env(), preview="front"),
            r"preview must be None or one of \('wheelbase',\)",
        ),
        (lambda: TrueRoadObservation(_env(), preview="wheelbase", preview_s=0.1), "not both"),
        (
            lambda: TrueRoadObservation(gym.make("road_env/HalfCar-v0"), preview="wheelbase"),
            "needs the full car",
        ),
    ],
)
def test_bad_preview(make, match):
    with pytest.raises(ValueError, match=match):
        make()
