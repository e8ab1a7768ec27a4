"""The one estimator contract (``estimators.models.base``), run over every registered model, and scikit-learn's
own ``check_estimator`` with each model's declared expected failures."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.model_selection import GridSearchCV, TimeSeriesSplit, cross_val_score
from sklearn.utils.estimator_checks import parametrize_with_checks

from estimators import (
    ARXEstimator,
    BPEstimator,
    KalmanRoadEstimator,
    NARXEstimator,
    NotFittedError,
    RoadEstimator,
    WienerEstimator,
    load_estimator,
)
from estimators.models import KINDS, estimator_class
from estimators.models.neural_residual import NeuralResidualEstimator
from estimators.models.wiener_bank import WienerBankEstimator
from road_env.simulate import simulate

SENSORS = ("heave_acc", "pitch_acc")
LAG_S = 0.05  # 5 samples

_SMALL_LINEAR = {"window_s": 0.5, "weighting": "full"}

#: A small instance of every registered kind, at the same lag, reading the same sensors.
FACTORIES = {
    "wiener": lambda: WienerEstimator(SENSORS, lag_s=LAG_S, window_s=0.5, weighting="full"),
    "kalman": lambda: KalmanRoadEstimator(SENSORS, road_class="C", lag_s=LAG_S),
    "narx": lambda: NARXEstimator(hidden_sizes=(3,), epochs=8, sensors=SENSORS, dt=0.01, lag_s=LAG_S),
    "bp": lambda: BPEstimator(hidden_sizes=(3,), epochs=8, sensors=SENSORS, dt=0.01, lag_s=LAG_S),
    "arx": lambda: ARXEstimator(sensors=SENSORS, dt=0.01, lag_s=LAG_S),
    "neural": lambda: NeuralResidualEstimator(
        SENSORS, lag_s=LAG_S, linear=_SMALL_LINEAR, channels=4, n_layers=3, epochs=2, batch_size=1
    ),
    "bank": lambda: WienerBankEstimator(SENSORS, lag_s=LAG_S, linear=_SMALL_LINEAR, n_bins=2),
}


def test_every_registered_kind_is_covered():
    assert set(FACTORIES) == set(KINDS)
    for kind in KINDS:
        assert issubclass(estimator_class(kind), RoadEstimator)


def test_every_kind_is_importable_from_the_package():
    import estimators

    for kind in KINDS:
        cls = estimator_class(kind)
        assert getattr(estimators, cls.__name__) is cls, kind
        assert cls.__name__ in estimators.__all__, kind


@pytest.fixture(scope="module")
def records():
    sim = simulate(
        "full", channels=SENSORS, road_class="C", speed_kmh=60.0, duration_s=6.0, n_records=3, seed=4
    )
    return sim.channels, sim.road[..., 0]


@pytest.fixture(scope="module", params=sorted(FACTORIES))
def fitted(request, records):
    u, y = records
    return request.param, FACTORIES[request.param]().fit(u[:2], y[:2])


def test_unfitted_use_raises_not_fitted(records):
    u, _ = records
    for make in FACTORIES.values():
        with pytest.raises(NotFittedError):
            make().predict(u[0])


def test_fit_predict_shapes_in_every_input_form(fitted, records):
    _, est = fitted
    u, _ = records
    one = est.predict(u[2])
    assert one.shape == (u.shape[1],)
    if not isinstance(est, KalmanRoadEstimator):  # the filter takes one record at a time
        assert np.asarray(est.predict(u)).shape == u.shape[:2]
        listed = est.predict(list(u))
        assert isinstance(listed, list) and len(listed) == 3
        np.testing.assert_allclose(listed[2], one, rtol=1e-12, atol=1e-15)
    assert est.lag_steps_ == round(LAG_S / 0.01) and est.lag_s_ == pytest.approx(LAG_S)
    assert est.n_features_in_ == len(SENSORS)


def test_nan_policy_and_lag_alignment(fitted, records):
    """NaN exactly on the last ``lag`` samples (plus missing taps at the start); the estimate at ``p`` uses
    inputs up to ``p + lag`` only; a NaN input is refused naming its sample."""
    _, est = fitted
    u, _ = records
    pred = est.predict(u[2])
    L = est.lag_steps_
    assert np.isnan(pred[-L:]).all()
    finite = np.flatnonzero(np.isfinite(pred))
    assert finite[-1] == len(pred) - L - 1 and np.isfinite(pred[finite[0] : finite[-1] + 1]).all()
    p = finite[0] + (finite[-1] - finite[0]) // 2
    u2 = u[2].copy()
    u2[p + L + 1 :] += 5.0  # change only the future beyond the lag
    np.testing.assert_allclose(est.predict(u2)[: p + 1], pred[: p + 1], rtol=1e-9, atol=1e-12)  # FFT rounding
    u2[p : p + L + 1] += 5.0  # the samples up to p + lag do matter
    assert est.predict(u2)[p] != pred[p]
    bad = u[2].copy()
    bad[37, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN or inf.*sample 37"):
        est.predict(bad)


def test_save_load_is_bit_identical(fitted, records, tmp_path):
    kind, est = fitted
    u, _ = records
    path = est.save(tmp_path / f"{kind}.pt")
    loaded = load_estimator(path)
    assert type(loaded) is type(est)
    assert loaded.get_params() == est.get_params()
    np.testing.assert_array_equal(loaded.predict(u[2]), est.predict(u[2]))


def test_stepper_equals_predict(fitted, records):
    _, est = fitted
    u, _ = records
    st = est.stepper(2)
    assert st.lag_steps == est.lag_steps_
    streamed = np.stack([st.step(u[1:3, k]) for k in range(u.shape[1])], axis=1)
    for i, rec in enumerate(u[1:3]):
        pred = est.predict(rec)
        L = est.lag_steps_
        shifted = np.full_like(pred, np.nan)
        shifted[: len(pred) - L] = streamed[i, L:]
        ok = np.isfinite(pred)
        np.testing.assert_allclose(shifted[ok], pred[ok], rtol=1e-9, atol=1e-12)


def test_score_is_pearson_r_of_the_finite_estimate(fitted, records):
    _, est = fitted
    u, y = records
    pred = est.predict(u[2])
    keep = np.isfinite(pred)
    assert est.score(u[2], y[2]) == pytest.approx(np.corrcoef(pred[keep], y[2][keep])[0, 1], rel=1e-12)


# ------------------------------------------------------------------------------------------ scikit-learn
SKLEARN_INSTANCES = [
    WienerEstimator(sensors=None, window_s=0.03, weighting="full"),
    KalmanRoadEstimator(),
    NARXEstimator(input_delays=(0, 1), hidden_sizes=(3,), epochs=20),
    BPEstimator(input_delays=(0, 1), hidden_sizes=(3,), epochs=20),
    ARXEstimator(input_delays=(0, 1)),
]


@parametrize_with_checks(SKLEARN_INSTANCES, expected_failed_checks=lambda est: est.sklearn_expected_failures)
def test_scikit_learn_check_estimator(estimator, check):
    check(estimator)


def test_expected_failures_each_have_a_reason():
    for est in SKLEARN_INSTANCES:
        for name, reason in est.sklearn_expected_failures.items():
            assert name.startswith("check_") and len(reason) > 30, (type(est).__name__, name)


def test_grid_search_over_a_narx_setting(records):
    u, y = records
    search = GridSearchCV(
        NARXEstimator(sensors=SENSORS, dt=0.01, epochs=15),
        {"hidden_sizes": [(2,), (4,)]},
        cv=TimeSeriesSplit(3),
    )
    search.fit(u[0], y[0])
    assert search.best_params_["hidden_sizes"] in [(2,), (4,)]
    assert np.isfinite(search.cv_results_["mean_test_score"]).all()
    assert search.best_estimator_.n_features_in_ == 2


def test_cross_val_score_with_time_series_split():
    sim = simulate("full", channels=SENSORS, road_class="C", speed_kmh=60.0, duration_s=60.0, seed=4)
    u, y = sim.channels[0], sim.road[0, :, 0]
    cv = TimeSeriesSplit(3)  # train on the past, score on the next stretch
    arx = cross_val_score(ARXEstimator(sensors=SENSORS, dt=0.01), u, y, cv=cv)
    assert arx.shape == (3,) and np.isfinite(arx).all()
    wiener = cross_val_score(
        WienerEstimator(SENSORS, window_s=2.0, lag_s=0.3), u, y, cv=cv, params={"speed": float(sim.speed[0])}
    )
    assert np.isfinite(wiener).all() and wiener.mean() > 0.4  # full-band R on later, unseen road
