"""Model-based road estimation: a Kalman filter on the vehicle state augmented with road states (the physics
baseline; it is told the vehicle's matrices, the speed and the road and noise levels).

Road model, per track at the front axle: the exact discretisation of the first-order shaping filter
``q' = −2π n_lo v q + π n0 √(2 Gd(n0) v) w`` (unit white noise ``w``), whose PSD equals the ISO line
``Gd(n0)(n0/n)²/v`` well above ``n_lo·v`` and levels off below. A shift register of past front-road samples
carries the road to the rear axle (wheelbase/v later, linearly interpolated between samples) and holds the
delayed estimates a fixed-lag smoother needs: the estimate of the register entry ``lag`` steps back is the
fixed-lag-smoothed road. Tracks are modelled as independent (the filter ignores left/right coherency; with
heave + pitch only, left and right cannot be told apart anyway). Steady-state gain from the discrete algebraic
Riccati equation (``scipy.linalg.solve_discrete_are``); an RTS pass gives the offline (non-causal) smoother.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
import scipy.linalg
import torch

from road_env.road import DEFAULT_BAND, N0, validate_band
from road_env.road.iso8608 import as_gd_n0
from road_env.spectral import channel_rms
from road_env.validation import check_param, kmh_to_m_s, non_negative, positive
from road_env.vehicle import (
    FullCarParams,
    HalfCarParams,
    QuarterCarParams,
    build_model,
    discretize,
    state_space,
)

from .base import RoadEstimator, check_sensors, lag_in_samples

__all__ = ["KalmanRoadEstimator"]

#: Fitted arrays a save file holds (the rest is recomputed from them and the settings).
_ARRAYS = ("F_", "H_", "Q_", "R_", "K_", "P_prior_", "smoother_gain_", "columns_")


def _solve_dare(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Stabilising solution X of ``X = AᵀXA − AᵀXB(R + BᵀXB)⁻¹BᵀXA + Q``.

    ``scipy.linalg.solve_discrete_are`` first; where its Schur reordering fails (near noise-free sensors make
    the pencil ill-conditioned) the structure-preserving doubling algorithm (Chu et al. 2004), which converges
    quadratically and needs only linear solves, is used instead.
    """
    try:
        return scipy.linalg.solve_discrete_are(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError):
        pass
    n = A.shape[0]
    Ak, Gk, Hk = A.copy(), B @ np.linalg.solve(R, B.T), Q.copy()
    eye = np.eye(n)
    for _ in range(200):
        W = eye + Gk @ Hk
        WA = np.linalg.solve(W, Ak)
        WG = np.linalg.solve(W, Gk)
        H_next = Hk + Ak.T @ Hk @ WA
        Gk = Gk + Ak @ WG @ Ak.T
        Ak = Ak @ WA
        done = np.linalg.norm(H_next - Hk) <= 1e-12 * max(1.0, np.linalg.norm(H_next))
        Hk = 0.5 * (H_next + H_next.T)
        if done:
            return Hk
    raise ValueError("the Kalman Riccati equation did not converge (check the assumed noise and model)")


class KalmanRoadEstimator(RoadEstimator):
    """Fixed-lag Kalman estimate of the front-left road from body channels, for a known linear vehicle.

    Parameters
    ----------
    sensors : sequence of str
        Channel names of the columns of ``u`` (``"speed"`` columns are ignored).
    model : {"full", "half", "quarter"}
        Vehicle model the filter *assumes*.
    vehicle : params dataclass or None
        Vehicle parameters the filter assumes (they may differ from the true car: parameter mismatch).
    speed_kmh : float
        Speed [km/h] in [1, 250] the filter assumes (sets the rear delay and the road spectrum in time; converted
        to m/s once, in ``fit``).
    road_class : str or float
        ISO class or Gd(n0) [m³] of the assumed road spectrum.
    noise : float
        Assumed sensor-noise std as a fraction of channel RMS (floored at ``min_noise``).
    dt : float
        Sample interval [s].
    lag_s : float
        The estimate at index k is of the road at k (lag 0 = filter) using data up to k + lag_s.
    band : (float, float)
        Road band [cycles/m] (its lower edge is the shaping filter's corner).
    smoother : bool
        ``True`` runs a Rauch–Tung–Striebel smoother over the whole record (offline, P3); ``lag_s`` is then
        ignored.
    min_noise : float
        Floor of the assumed noise fraction (a noise-free filter is ill-conditioned).

    Notes
    -----
    ``fit`` needs no data (the model is known); it builds the augmented model and the steady-state gain.
    ``u`` and ``y`` are accepted so that it fits where any estimator fits (pipelines, cross-validation).

    Attributes
    ----------
    F_, H_, Q_, R_ : ndarray
        Augmented transition, output, process- and measurement-noise matrices.
    K_, P_prior_ : ndarray
        Steady-state Kalman gain and prior covariance.
    smoother_gain_ : ndarray
        Steady-state RTS gain.
    columns_ : ndarray of int
        Columns of ``u`` the filter reads.
    lag_steps_, n_vehicle_states_, n_reg_, target_index_, n_inputs_, n_features_in_ : int
    """

    _fitted_marker = "K_"
    #: scikit-learn's checks feed random data of 1–10 columns; the filter reads the physical channels it was
    #: built for, so every check that fits or predicts on other columns fails by design (contract test).
    sklearn_expected_failures: ClassVar[dict[str, str]] = {
        **{k: v for k, v in RoadEstimator.sklearn_expected_failures.items() if k != "check_fit1d"},
        **dict.fromkeys(
            (
                "check_dict_unchanged",
                "check_dont_overwrite_parameters",
                "check_dtype_object",
                "check_estimators_dtypes",
                "check_estimators_nan_inf",
                "check_estimators_pickle",
                "check_f_contiguous_array_estimator",
                "check_fit2d_1feature",
                "check_fit2d_1sample",
                "check_fit2d_predict1d",
                "check_fit_score_takes_y",
                "check_n_features_in_after_fitting",
                "check_pipeline_consistency",
                "check_positive_only_tag_during_fit",
                "check_regressor_data_not_an_array",
                "check_regressors_int",
                "check_regressors_no_decision_function",
                "check_regressors_train",
                "check_supervised_y_2d",
            ),
            "a model-based filter reads the named physical channels it models (heave_acc, pitch_acc); "
            "scikit-learn's random data with other columns is refused with a ValueError naming them",
        ),
    }

    def __init__(
        self,
        sensors: Sequence[str] = ("heave_acc", "pitch_acc"),
        model: str = "full",
        vehicle: FullCarParams | HalfCarParams | QuarterCarParams | None = None,
        speed_kmh: float = 60.0,
        road_class: str | float = "B",
        noise: float = 0.05,
        dt: float = 0.01,
        lag_s: float = 0.0,
        band: Sequence[float] = DEFAULT_BAND,
        smoother: bool = False,
        min_noise: float = 1e-3,
    ) -> None:
        self.sensors = sensors
        self.model = model
        self.vehicle = vehicle
        self.speed_kmh = speed_kmh
        self.road_class = road_class
        self.noise = noise
        self.dt = dt
        self.lag_s = lag_s
        self.band = band
        self.smoother = smoother
        self.min_noise = min_noise

    # ------------------------------------------------------------------ model
    def _validate_params(self) -> None:
        check_sensors(self.sensors, allow_none=False)
        check_param("speed_kmh", self.speed_kmh)
        positive("dt", self.dt, "s")
        non_negative("noise", self.noise, "fraction of channel RMS")
        positive("min_noise", self.min_noise, "fraction of channel RMS")
        lag_in_samples(self.lag_s, self.dt)
        validate_band(self.band)
        as_gd_n0(self.road_class)

    def fit(self, u: Any = None, y: Any = None) -> KalmanRoadEstimator:
        """Build the augmented model and steady-state gain. ``u`` and ``y`` are accepted and, when given,
        validated like any estimator's training data, but not used (class Notes)."""
        self._validate_params()
        sensors = tuple(self.sensors)
        if u is not None:
            if y is None:
                self._check_fit_data(u, np.zeros(len(np.asarray(u))), len(sensors))
            else:
                self._check_fit_data(u, y, len(sensors))
        lo, _ = validate_band(self.band)
        car = build_model(self.model, self.vehicle)
        chans = tuple(s for s in sensors if s != "speed")
        if not chans:
            raise ValueError("KalmanRoadEstimator needs at least one channel other than 'speed'")
        self.columns_ = np.array([i for i, s in enumerate(sensors) if s != "speed"])
        v, dt, gd = kmh_to_m_s(float(self.speed_kmh)), float(self.dt), as_gd_n0(self.road_class)
        dss = discretize(state_space(car, chans), dt)
        n_x = dss.Ad.shape[0]
        self.lag_steps_ = lag_in_samples(self.lag_s, dt)
        delay = car.wheelbase / (v * dt)  # rear delay in samples
        n_reg = max(int(np.floor(delay)) + 3, self.lag_steps_ + 2)
        S, e0, P, D1 = _road_register(car, n_reg, delay, lo * v, gd * v, dt)
        n_r = S.shape[0]
        F = np.block([[dss.Ad, dss.B0 @ P + dss.B1 @ P @ S], [np.zeros((n_r, n_x)), S]])
        Gw = np.vstack([dss.B1 @ P @ e0, e0])
        ssc = dss.continuous
        H = np.hstack([ssc.C, ssc.Dq @ P + ssc.Dqd @ P @ D1 / dt])
        sigma = max(float(self.noise), float(self.min_noise)) * channel_rms(car, chans, gd, v, self.band)
        Q = Gw @ Gw.T
        R = np.diag(sigma**2)
        Pp = _solve_dare(F.T, H.T, Q, R)  # prior covariance
        K = Pp @ H.T @ np.linalg.inv(H @ Pp @ H.T + R)
        self.F_, self.H_, self.Q_, self.R_, self.K_, self.P_prior_ = F, H, Q, R, K, Pp
        # RTS gain C = P_f Fᵀ P_p⁻¹ with the steady-state covariances. P_p is nearly singular (register entries
        # are copies of earlier ones, with no new noise), so LAPACK warns about its condition; the gain is still
        # accurate where it matters (the smoother reaches R_max within 2 %, tests/estimators/test_kalman.py).
        Pf = (np.eye(F.shape[0]) - K @ H) @ Pp
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
            self.smoother_gain_ = scipy.linalg.solve(Pp, F @ Pf, assume_a="sym").T
        self._set_sizes(n_x, n_reg)
        return self

    def _set_sizes(self, n_vehicle_states: int, n_reg: int) -> None:
        self.n_vehicle_states_, self.n_reg_ = int(n_vehicle_states), int(n_reg)
        self.target_index_ = self.n_vehicle_states_ + self.lag_steps_  # track 0 (left), entry `lag` back
        self.n_inputs_ = self.n_features_in_ = len(tuple(self.sensors))

    # ------------------------------------------------------------------ inference
    def _check(self, u: Any) -> np.ndarray:
        self._check_is_fitted()
        us, form = self._check_inputs(u, len(tuple(self.sensors)))
        if form != "single":
            raise ValueError("KalmanRoadEstimator.predict takes one record (T, n_sensors) at a time")
        return us[0][:, self.columns_]

    def _filter(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Steady-state filtered estimates x_{k|k} and priors x_{k|k−1}, shape (T, n)."""
        F, H, K = self.F_, self.H_, self.K_
        n = F.shape[0]
        xs, xp = np.empty((y.shape[0], n)), np.empty((y.shape[0], n))
        x = np.zeros(n)
        IKH = np.eye(n) - K @ H
        for k in range(y.shape[0]):
            xp[k] = x
            x = IKH @ x + K @ y[k]
            xs[k] = x
            x = F @ x
        return xs, xp

    def predict(self, u: Any) -> np.ndarray:
        """Front-left road estimate [m] aligned with the input's time axis; the last ``lag`` samples are NaN
        (filter / fixed-lag mode), none with ``smoother=True``."""
        y = self._check(u)
        xs, xp = self._filter(y)
        if self.smoother:
            return self._rts(xs, xp)[:, self.n_vehicle_states_]
        out = np.full(y.shape[0], np.nan)
        L = self.lag_steps_
        est = xs[:, self.target_index_]
        out[: y.shape[0] - L] = est[L:]
        return out

    def _rts(self, xs: np.ndarray, xp: np.ndarray) -> np.ndarray:
        """Rauch–Tung–Striebel smoothing with the steady-state covariances."""
        Cs = self.smoother_gain_
        out = xs.copy()
        for k in range(xs.shape[0] - 2, -1, -1):
            out[k] = xs[k] + Cs @ (out[k + 1] - xp[k + 1])
        return out

    @property
    def lag_s_(self) -> float:
        """The fitted lag [s]; 0 for the (offline) smoother."""
        self._check_is_fitted()
        return 0.0 if self.smoother else self.lag_steps_ * float(self.dt)

    # ------------------------------------------------------------------ streaming and files
    def stepper(self, n_envs: int = 1) -> Any:
        """The steady-state filter step by step (:class:`~estimators.streaming.recursive.KalmanStepper`)."""
        from estimators.streaming.recursive import KalmanStepper

        return KalmanStepper(self, n_envs)

    def _get_state(self) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
        meta = {"n_vehicle_states": self.n_vehicle_states_, "n_reg": self.n_reg_}
        return meta, {name: torch.from_numpy(np.asarray(getattr(self, name))) for name in _ARRAYS}

    def _set_state(self, meta: dict[str, Any], tensors: dict[str, torch.Tensor]) -> None:
        arrays = {name: tensors[name].numpy().copy() for name in _ARRAYS}
        n = arrays["F_"].shape[0]
        n_y = len(arrays["columns_"])
        for name, shape in (("F_", (n, n)), ("H_", (n_y, n)), ("K_", (n, n_y)), ("smoother_gain_", (n, n))):
            self._check_shape(name, arrays[name], shape)
        for name, value in arrays.items():
            setattr(self, name, value)
        self.lag_steps_ = lag_in_samples(self.lag_s, self.dt)
        self._set_sizes(int(meta["n_vehicle_states"]), int(meta["n_reg"]))


def _road_register(
    car: Any, n_reg: int, delay: float, a_speed: float, gd_v: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Shift-register road model per track (module docstring): transition ``S``, noise input ``e0``, the map
    ``P`` from the registers to the corner road inputs (rear = front ``delay`` samples later, interpolated) and
    the backward difference ``D1`` of each register entry (for the road velocity).

    ``a_speed`` = n_lo·v [1/s] sets the shaping filter's corner; ``gd_v`` = Gd(n0)·v its level."""
    n_tracks, n_c = (2 if car.name == "full" else 1), car.n_corners
    a = 2 * np.pi * a_speed
    alpha = np.exp(-a * dt)
    beta = np.pi * N0 * np.sqrt(2 * gd_v) * np.sqrt((1 - alpha**2) / (2 * a))  # exact discrete variance
    n_r = n_tracks * n_reg
    S = np.zeros((n_r, n_r))
    e0 = np.zeros((n_r, n_tracks))
    D1 = np.zeros((n_r, n_r))
    for t in range(n_tracks):
        o = t * n_reg
        S[o, o] = alpha
        S[o + 1 : o + n_reg, o : o + n_reg - 1] = np.eye(n_reg - 1)
        e0[o, t] = beta
        D1[o : o + n_reg - 1, o : o + n_reg - 1] = np.eye(n_reg - 1)
        D1[o : o + n_reg - 1, o + 1 : o + n_reg] -= np.eye(n_reg - 1)
    P = np.zeros((n_c, n_r))
    i0, frac = int(np.floor(delay)), delay - np.floor(delay)
    for c in range(n_c):
        o = int(car.is_right[c]) * n_reg
        if car.is_rear[c]:
            P[c, o + i0] += 1 - frac
            P[c, o + i0 + 1] += frac
        else:
            P[c, o] = 1.0
    return S, e0, P, D1
