"""Streaming forms of the recursive estimators: the steady-state Kalman filter
(:class:`~estimators.models.kalman.KalmanRoadEstimator`) and the tapped-delay estimators (ARX, NARX, BP), one
state per environment. Each equals its estimator's ``predict`` sample by sample (``tests/estimators``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from estimators.models.mlp import activation_function, forward_from_net_input, numpy_layers
from estimators.models.scaling import scale, unscale

from .protocol import check_step_input, mask_index

__all__ = ["ARXStepper", "KalmanStepper", "MLPStepper", "TappedDelayStepper"]


class KalmanStepper:
    """Steady-state Kalman filter of :class:`~estimators.models.kalman.KalmanRoadEstimator`, one state per env."""

    def __init__(self, est: Any, n_envs: int) -> None:
        est._check_is_fitted()
        if est.smoother:
            raise ValueError("a smoother (offline, non-causal) KalmanRoadEstimator has no streaming form")
        self.n_envs, self.n_sensors = int(n_envs), len(est.sensors)
        self.lag_steps = int(est.lag_steps_)
        self.columns = np.asarray(est.columns_)
        F, H, K = est.F_, est.H_, est.K_
        n = F.shape[0]
        self._IKH_T = np.ascontiguousarray((np.eye(n) - K @ H).T)
        self._K_T = np.ascontiguousarray(K.T)
        self._F_T = np.ascontiguousarray(F.T)
        self._target = int(est.target_index_)
        self._x = np.zeros((self.n_envs, n))  # prior x_{k|k-1}

    def reset(self, mask: np.ndarray | None = None) -> None:
        self._x[mask_index(mask, self.n_envs)] = 0.0

    def step(self, u_k: np.ndarray) -> np.ndarray:
        y = check_step_input(u_k, self.n_envs, self.n_sensors)[:, self.columns]
        post = self._x @ self._IKH_T + y @ self._K_T
        self._x = post @ self._F_T
        return post[:, self._target].copy()


class TappedDelayStepper:
    """Ring buffers shared by the tapped-delay estimators: the last ``max(input_delays)`` inputs and the last
    ``max(feedback_delays)`` outputs fed back; outputs are NaN until every input tap exists."""

    def __init__(self, est: Any, n_envs: int, y_init: float) -> None:
        est._check_is_fitted()
        self.n_envs, self.n_sensors = int(n_envs), int(est.n_inputs_)
        self.lag_steps = int(est.lag_steps_)
        self.du = np.asarray(est.input_delays_)
        self.dy = np.asarray(est.feedback_delays_, dtype=np.int64)
        self.k0 = int(self.du.max())
        self.y_init = float(y_init)
        self._u = np.zeros((self.n_envs, self.k0 + 1, self.n_sensors))  # newest last
        self._y = np.full((self.n_envs, max(1, int(self.dy.max()) if self.dy.size else 1)), self.y_init)
        self._k = np.zeros(self.n_envs, dtype=np.int64)

    def reset(self, mask: np.ndarray | None = None) -> None:
        i = mask_index(mask, self.n_envs)
        self._u[i] = 0.0
        self._y[i] = self.y_init
        self._k[i] = 0

    def _push(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Store input ``u`` (n, n_in); return the input taps (n, n_du, n_in) and feedback taps (n, n_dy)."""
        self._u[:, :-1] = self._u[:, 1:]
        self._u[:, -1] = u
        return self._u[:, self.k0 - self.du], self._y[:, self._y.shape[1] - self.dy]

    def _feed_back(self, out: np.ndarray) -> np.ndarray:
        """Store output ``out`` (n,) for feedback; return it where defined, NaN before the first full tap."""
        ready = self._k >= self.k0
        self._y[:, :-1] = self._y[:, 1:]
        self._y[:, -1] = np.where(ready, out, self.y_init)
        self._k += 1
        return np.where(ready, out, np.nan)


class ARXStepper(TappedDelayStepper):
    """:class:`~estimators.models.arx.ARXEstimator` closed loop: ``y_k = Σ b_d u[k−d] + c + Σ a_i y[k−i]``."""

    def __init__(self, est: Any, n_envs: int) -> None:
        super().__init__(est, n_envs, est.y_init_)
        self.b = np.asarray(est.b_, dtype=np.float64)  # (n_du, n_in)
        self.a = np.asarray(est.a_, dtype=np.float64)
        self.c = float(est.c_)

    def step(self, u_k: np.ndarray) -> np.ndarray:
        taps, fb = self._push(check_step_input(u_k, self.n_envs, self.n_sensors))
        with np.errstate(over="ignore", invalid="ignore"):
            y = np.einsum("ndi,di->n", taps, self.b) + self.c + fb @ self.a
        return self._feed_back(y)


class MLPStepper(TappedDelayStepper):
    """:class:`~estimators.models.narx.NARXEstimator` / :class:`~estimators.models.bp.BPEstimator` closed loop in NumPy."""

    def __init__(self, est: Any, n_envs: int) -> None:
        super().__init__(est, n_envs, est.y_init_)  # y_init in scaled units
        self._layers = numpy_layers(est.network_)
        n_u = len(self.du) * self.n_sensors
        w0, b0 = self._layers[0]
        self._w0u, self._w0y, self._b0 = w0[:, :n_u].T.copy(), w0[:, n_u:].T.copy(), b0
        self._act = activation_function(est.activation, numpy=True)
        self._xs, self._ys = est.x_scaler_, est.y_scaler_

    def step(self, u_k: np.ndarray) -> np.ndarray:
        taps, fb = self._push(scale(self._xs, check_step_input(u_k, self.n_envs, self.n_sensors)))
        z = taps.reshape(self.n_envs, -1) @ self._w0u + self._b0  # delay-major
        with np.errstate(over="ignore", invalid="ignore"):
            if self.dy.size:
                z = z + fb @ self._w0y
            out = forward_from_net_input(z, self._layers[1:], self._act)
        est = self._feed_back(out)
        return np.where(np.isnan(est), np.nan, unscale(self._ys, out))
