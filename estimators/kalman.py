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

import numpy as np
import scipy.linalg

from road_env.road import DEFAULT_BAND, N0, validate_band
from road_env.road.iso8608 import as_gd_n0
from road_env.spectral import channel_rms
from road_env.vehicle import (
    FullCarParams,
    HalfCarParams,
    QuarterCarParams,
    build_model,
    discretize,
    state_space,
)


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


class KalmanRoadEstimator:
    """Fixed-lag Kalman estimate of the front-left road from body channels, for a known linear vehicle.

    Parameters
    ----------
    sensors: channel names of the columns of ``u`` (``"speed"`` columns are ignored).
    model, vehicle: the vehicle the filter *assumes* (it may differ from the true one: parameter mismatch).
    speed_kmh: speed [km/h] the filter assumes (sets the rear delay and the road spectrum in time).
    road_class: ISO class or Gd(n0) [m³] of the assumed road spectrum.
    noise: assumed sensor-noise std as a fraction of channel RMS (0 is floored at ``min_noise``).
    dt: sample interval [s]; lag_s: the estimate at index k is of the road at k (lag 0 = filter) using data up to
        k + lag_s; band: road band [cycles/m] (its lower edge is the shaping filter's corner).
    smoother: ``True`` runs a Rauch–Tung–Striebel smoother over the whole record (offline, P3); ``lag_s`` is
        then ignored.

    ``fit`` needs no data (the model is known); it builds the augmented model and the steady-state gain.
    """

    def __init__(
        self,
        sensors: Sequence[str] = ("heave_acc", "pitch_acc"),
        *,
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
        self.sensors = tuple(sensors)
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
    def fit(self, u: object = None, y: object = None) -> KalmanRoadEstimator:
        """Build the augmented model and steady-state gain (``u``, ``y`` are accepted for API symmetry, unused)."""
        if self.speed_kmh <= 0:
            raise ValueError(f"speed_kmh must be > 0 [km/h], got {self.speed_kmh!r}")
        if self.lag_s < 0:
            raise ValueError(f"lag_s must be >= 0 [s], got {self.lag_s!r}")
        lo, _ = validate_band(self.band)
        car = build_model(self.model, self.vehicle)
        chans = tuple(s for s in self.sensors if s != "speed")
        if not chans:
            raise ValueError("KalmanRoadEstimator needs at least one channel other than 'speed'")
        self.columns_ = np.array([i for i, s in enumerate(self.sensors) if s != "speed"])
        v, dt, gd = self.speed_kmh / 3.6, self.dt, as_gd_n0(self.road_class)
        dss = discretize(state_space(car, chans), dt)
        n_x, n_c = dss.Ad.shape[0], car.n_corners
        n_tracks = 2 if car.name == "full" else 1
        delay = car.wheelbase / (v * dt)  # rear delay in samples
        self.lag_steps_ = round(self.lag_s / dt)
        n_reg = max(int(np.floor(delay)) + 3, self.lag_steps_ + 2)

        # register of each track: entries r_k, r_{k-1}, ..., r_{k-n_reg+1}
        a = 2 * np.pi * lo * v
        alpha = np.exp(-a * dt)
        beta = np.pi * N0 * np.sqrt(2 * gd * v) * np.sqrt((1 - alpha**2) / (2 * a))  # exact discrete variance
        n_r = n_tracks * n_reg
        S = np.zeros((n_r, n_r))
        e0 = np.zeros((n_r, n_tracks))
        for t in range(n_tracks):
            o = t * n_reg
            S[o, o] = alpha
            S[o + 1 : o + n_reg, o : o + n_reg - 1] = np.eye(n_reg - 1)
            e0[o, t] = beta
        P = np.zeros((n_c, n_r))  # register → corner road inputs
        i0, frac = int(np.floor(delay)), delay - np.floor(delay)
        for c in range(n_c):
            o = int(car.is_right[c]) * n_reg
            if car.is_rear[c]:
                P[c, o + i0] += 1 - frac
                P[c, o + i0 + 1] += frac
            else:
                P[c, o] = 1.0
        F = np.block([[dss.Ad, dss.B0 @ P + dss.B1 @ P @ S], [np.zeros((n_r, n_x)), S]])
        Gw = np.vstack([dss.B1 @ P @ e0, e0])
        D1 = np.zeros((n_r, n_r))  # backward difference r_k − r_{k−1} per register entry, for road velocity
        for t in range(n_tracks):
            o = t * n_reg
            D1[o : o + n_reg - 1, o : o + n_reg - 1] = np.eye(n_reg - 1)
            D1[o : o + n_reg - 1, o + 1 : o + n_reg] -= np.eye(n_reg - 1)
        ssc = dss.continuous
        H = np.hstack([ssc.C, ssc.Dq @ P + ssc.Dqd @ P @ D1 / dt])
        sigma = max(self.noise, self.min_noise) * channel_rms(car, chans, gd, v, self.band)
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
        self.n_vehicle_states_, self.n_reg_ = n_x, n_reg
        self.target_index_ = n_x + self.lag_steps_  # track 0 (left), entry `lag` back
        return self

    # ------------------------------------------------------------------ inference
    def _check(self, u: np.ndarray) -> np.ndarray:
        if not hasattr(self, "K_"):
            raise ValueError("KalmanRoadEstimator is not fitted yet; call fit() first")
        u = np.asarray(u, float)
        if u.ndim == 1:
            u = u[:, None]
        if u.ndim != 2 or u.shape[1] != len(self.sensors):
            raise ValueError(
                f"u must have shape (T, {len(self.sensors)}) for sensors {self.sensors}, got {u.shape}"
            )
        if not np.isfinite(u).all():
            raise ValueError("u contains NaN or inf")
        return u[:, self.columns_]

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

    def predict(self, u: np.ndarray) -> np.ndarray:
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
        return 0.0 if self.smoother else self.lag_steps_ * self.dt

    def __repr__(self) -> str:
        return (
            f"KalmanRoadEstimator(sensors={self.sensors}, model={self.model!r}, speed_kmh={self.speed_kmh}, "
            f"road_class={self.road_class!r}, noise={self.noise}, lag_s={self.lag_s}, smoother={self.smoother})"
        )
