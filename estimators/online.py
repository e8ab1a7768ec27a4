"""Streaming (step-by-step) form of the road estimators, vectorised over environments.

Estimators' ``predict`` works on whole records; an observation wrapper needs one estimate per step. The
protocol::

    st = stepper(est, n_envs)          # or est.stepper(n_envs) where an estimator provides it
    st.reset(mask=None)                # clear the state of all (or the masked) environments
    r = st.step(u_k)                   # u_k: (n_envs, n_sensors) newest samples -> (n_envs,) newest estimate

``step`` returns the estimate of the front-left road ``lag_s`` ago (``st.lag_steps`` samples before ``u_k``):
for a record ``u`` fed sample by sample, the value returned at sample ``k`` equals ``est.predict(u)[k - L]``.

Start of a record: the recursive estimators (Kalman, ARX, NARX) start exactly like ``predict`` (zero state,
respectively NaN until their input taps exist, then the feedback initial value ``y_init_``). The FIR estimators
(:class:`~estimators.window.WienerEstimator`, whose window is ~12 s) treat the time before the first sample as
zero input — the car at rest, which is how every environment episode starts (static equilibrium) — so they are
defined from the first step; they equal ``predict`` on the record preceded by ``W − 1`` zeros.

Implemented: :class:`~estimators.kalman.KalmanRoadEstimator` (``x ← (I − KH) x + K y`` then ``x ← F x``),
:class:`~estimators.window.WienerEstimator` (FIR over a ring buffer; block-tied older taps computed some steps
ahead in one product), :class:`~estimators.arx.ARXEstimator`,
:class:`~estimators.narx.NARXEstimator` and :class:`~estimators.bp.BPEstimator` (ring buffers of delayed
inputs and fed-back outputs and a NumPy forward pass). Anything else with ``predict`` gets
:class:`SlidingWindowStepper` (recomputes ``predict`` over a window every step; slow, warns).
"""

from __future__ import annotations

import warnings
from typing import Any, Protocol

import numpy as np
import scipy.special

__all__ = [
    "ARXStepper",
    "EstimatorStepper",
    "FIRStepper",
    "KalmanStepper",
    "MLPStepper",
    "SlidingWindowStepper",
    "estimator_lag_steps",
    "estimator_sensors",
    "stepper",
]


class EstimatorStepper(Protocol):
    """Streaming estimator state for ``n_envs`` environments."""

    n_envs: int
    n_sensors: int
    lag_steps: int

    def reset(self, mask: np.ndarray | None = None) -> None: ...

    def step(self, u_k: np.ndarray) -> np.ndarray: ...


def _mask_idx(mask: np.ndarray | None, n: int) -> np.ndarray | slice:
    if mask is None:
        return slice(None)
    m = np.asarray(mask, dtype=bool)
    if m.shape != (n,):
        raise ValueError(f"mask must be a bool array of shape ({n},), got shape {m.shape}")
    return m


def _check_u(u_k: np.ndarray, n: int, m: int) -> np.ndarray:
    u = np.asarray(u_k, dtype=np.float64)
    if u.shape != (n, m):
        raise ValueError(f"u_k must have shape (n_envs, n_sensors) = ({n}, {m}), got {u.shape}")
    return u


def estimator_sensors(est: Any) -> tuple[str, ...] | None:
    """The channel names an estimator reads (None when it does not name them)."""
    s = getattr(est, "sensors", None)
    return None if s is None else tuple(s)


def estimator_lag_steps(est: Any) -> int:
    """Lag in samples (``lag_steps_`` of a fitted estimator, else ``round(lag_s / dt)``)."""
    if hasattr(est, "lag_steps_"):
        return int(est.lag_steps_)
    lag_s = float(getattr(est, "lag_s", 0.0) or 0.0)
    dt = float(getattr(est, "dt", None) or 0.01)
    return round(lag_s / dt)


# ------------------------------------------------------------------------------------------------- Kalman
class KalmanStepper:
    """Steady-state Kalman filter of :class:`~estimators.kalman.KalmanRoadEstimator`, one state per env."""

    def __init__(self, est: Any, n_envs: int) -> None:
        if not hasattr(est, "K_"):
            est.fit()
        if getattr(est, "smoother", False):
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
        self._x[_mask_idx(mask, self.n_envs)] = 0.0

    def step(self, u_k: np.ndarray) -> np.ndarray:
        y = _check_u(u_k, self.n_envs, self.n_sensors)[:, self.columns]
        post = self._x @ self._IKH_T + y @ self._K_T
        self._x = post @ self._F_T
        return post[:, self._target].copy()


# ------------------------------------------------------------------------------------------------- FIR
class FIRStepper:
    """FIR estimators (:class:`~estimators.window.WienerEstimator`): ``ŷ = Σ_d s^d Σ_c Σ_j w[d,c,j] x_c[k−j]``.

    The taps split into the newest ``n_dense`` (free weights) and, for an estimator fitted with ``block > 1``,
    older taps tied in blocks of ``block`` samples (one weight per block, exactly equal in ``coef_``). A 12 s
    window is thousands of taps per environment, and one product over all of them streams the whole window
    through memory every step (what bounded the batched wrapper), so the two parts are computed differently:

    * dense taps: every step, one product over the newest ``n_dense`` samples, kept in a ring buffer written
      twice (at ``r`` and ``r + C``) so that they are one contiguous ``(n_dense·n_ch, n_envs)`` block (a GEMV);
    * tied taps: block ``b`` sums ``x`` over the ``block`` samples ending at ``τ − block·b`` (``τ = k −
      n_dense``), so this part is an ``n_blocks``-tap FIR on every ``block``-th moving sum ``m``, and reads
      nothing newer than ``τ``. It is computed ``D <= n_dense`` steps ahead, for ``D`` steps at once: the
      ``D`` new moving sums go to rings by phase (time mod ``block``), and per phase one Toeplitz matrix
      times that phase's ring (a GEMM: the history is read once per ``D`` steps instead of every step).

    Without usable ties (``block == 1``, a partial last block, weights not exactly equal, ``n_dense <
    block``) every tap is dense. Either way the result is ``predict``'s sum up to float64 rounding.
    """

    def __init__(self, est: Any, n_envs: int) -> None:
        from .window import SPEED_CENTER, SPEED_HALF_RANGE

        cols, speed_col, W, L = est._layout()
        self.n_envs, self.n_sensors = int(n_envs), len(est.sensors)
        self.lag_steps, self.W = int(L), int(W)
        self.cols = np.asarray(cols)
        # a slice where the channels are adjacent columns (the usual case): a view per step, not a gather
        c0 = int(self.cols[0])
        adjacent = np.array_equal(self.cols, np.arange(c0, c0 + len(cols)))
        self._xcols: slice | np.ndarray = slice(c0, c0 + len(cols)) if adjacent else self.cols
        self.speed_col = speed_col
        self._s0, self._s1 = SPEED_CENTER, SPEED_HALF_RANGE
        coef = np.asarray(est.coef_, dtype=np.float64)  # (deg+1, n_ch, W); tap j multiplies x[k - j]
        self.deg = coef.shape[0] - 1
        n, n_ch, n_p = self.n_envs, len(cols), self.deg + 1
        nd, B = _tied_layout(est, coef, L)
        NB = (W - nd) // B
        self.n_dense, self.block, self.n_blocks = nd, B, NB
        # dense taps oldest first (the ring's time order), flattened (n_dense·n_ch) per speed power
        wd = coef[:, :, :nd][:, :, ::-1].transpose(0, 2, 1)
        self._wd = np.ascontiguousarray(wd.reshape(n_p, nd * n_ch))
        self._pow = np.arange(n_p)[:, None]
        self._k = 0  # samples fed: one clock for all environments (a reset clears their state, not time)
        D = B * (nd // B)  # steps computed ahead: a multiple of block, <= n_dense
        self._C = nd + B if NB else nd  # x ring: the dense taps, and the D + block - 1 samples of D sums
        self._x = np.zeros((2 * self._C, n_ch, n))  # time-major, envs last
        self._D = D if NB else 0
        if NB:
            Q = NB + D // B - 1  # moving sums one phase's look-ahead reads
            self._Q = Q
            self._Cm = NB + nd // B + 2  # phase ring: oldest sum read … newest written
            self._m = np.zeros((B, 2 * self._Cm, n_ch, n))  # written twice too (at j and j + Cm)
            # Toeplitz rows (q, d), columns (sum i of the phase window, c): block b = q + NB - 1 - i
            v = coef[:, :, nd::B][:, :, ::-1].transpose(0, 2, 1)  # (d, NB, c), oldest block first
            T = np.zeros((D // B, n_p, Q, n_ch))
            for q in range(D // B):
                T[q, :, q : q + NB] = v
            self._T = T.reshape(D // B * n_p, Q * n_ch)
            self._ahead = np.zeros((B, D // B, n_p, n))  # tied part of step k0 + i at [i % B, i // B]

    def reset(self, mask: np.ndarray | None = None) -> None:
        i = _mask_idx(mask, self.n_envs)
        self._x[..., i] = 0.0
        if self.n_blocks:
            self._m[..., i] = 0.0
            self._ahead[..., i] = 0.0  # zero input before now: no tied part until the next look-ahead

    def step(self, u_k: np.ndarray) -> np.ndarray:
        u = _check_u(u_k, self.n_envs, self.n_sensors)
        k, C = self._k, self._C
        r = k % C
        x = u[:, self._xcols].T
        self._x[r] = x
        self._x[r + C] = x
        if self.n_blocks and k % self._D == 0:
            self._look_ahead(k)
        self._k = k + 1
        return self._output(k, u)

    def step_reset(self, u_k: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """Start new episodes in the ``mask`` environments with sample ``u_k`` while the others do not step.

        The masked ones are cleared and get ``u_k`` as their newest sample (zero input before it, as after
        :meth:`reset` then :meth:`step`); the others keep their state and the clock stays. Returns the estimate
        at the newest sample of every environment (the others' from their unchanged state: what their last
        step returned, given the same speed in ``u_k``).
        """
        u = _check_u(u_k, self.n_envs, self.n_sensors)
        m = np.asarray(_mask_idx(mask, self.n_envs))
        self.reset(m)
        # the newest sample's time: no moving sum of it exists yet (look-aheads sum times before theirs)
        k, C = self._k - 1, self._C
        r = k % C
        x = u[:, self._xcols].T
        self._x[r][:, m] = x[:, m]
        self._x[r + C][:, m] = x[:, m]
        return self._output(k, u)

    def _look_ahead(self, k0: int) -> None:
        """Moving sums of times ``k0 − D … k0 − 1`` into the phase rings, then the tied part of steps ``k0 …
        k0 + D − 1``: step ``k0 + i`` with ``i ≡ p (mod block)`` reads ``Q`` consecutive sums of phase
        ``τ mod block`` (``τ = k0 + p − n_dense``), the newest at ``k0 − 1`` or before as ``D <= n_dense``."""
        B, NB, C, Cm, D, Q, n = self.block, self.n_blocks, self._C, self._Cm, self._D, self._Q, self.n_envs
        a = (k0 - D - B + 1) % C  # row of the oldest sample they sum (the ring holds back to k0 - C + 1)
        win = self._x[a : a + D + B - 1]
        m = win[:D].copy()
        for j in range(1, B):
            m += win[j : j + D]
        m = m.reshape(D // B, B, -1, n)  # [q, j]: time k0 - D + B·q + j
        for j in range(B):
            t = k0 - D + j
            ring, rows = self._m[t % B], (t // B + np.arange(D // B)) % Cm
            ring[rows] = m[:, j]
            ring[rows + Cm] = m[:, j]
        for p in range(B):
            t = k0 + p - self.n_dense
            a = (t // B - NB + 1) % Cm
            z = self._m[t % B, a : a + Q].reshape(-1, n)
            np.matmul(self._T, z, out=self._ahead[p].reshape(-1, n))

    def _output(self, k: int, u: np.ndarray) -> np.ndarray:
        """Estimate at time ``k`` (the newest sample; ``u`` holds its speed)."""
        nd = self.n_dense
        a = (k - nd + 1) % self._C
        parts = self._wd @ self._x[a : a + nd].reshape(-1, self.n_envs)  # (deg+1, n), oldest … newest
        if self.n_blocks:
            i = k % self._D
            parts += self._ahead[i % self.block, i // self.block]
        if self.deg == 0:
            return parts[0]
        s = (u[:, self.speed_col] - self._s0) / self._s1
        return (parts * s[None, :] ** self._pow).sum(axis=0)


def _tied_layout(est: Any, coef: np.ndarray, L: int) -> tuple[int, int]:
    """``(n_dense, block)`` of an FIR estimator's taps: the newest ``n_dense`` free, the others in blocks of
    ``block`` exactly equal weights (from ``est._basis``, checked on ``coef``); ``(W, 1)`` when not so tied."""
    W = coef.shape[-1]
    B = getattr(est, "block", 1)
    basis = getattr(est, "_basis", None)
    if not isinstance(B, (int, np.integer)) or B <= 1 or basis is None:
        return W, 1
    lens = np.asarray(basis(W, L)).sum(axis=0)
    if (lens == 1).all():
        return W, 1
    nd, B = int(np.argmax(lens != 1)), int(B)
    if nd < B or not (lens[nd:] == B).all():  # a partial last block, or too few dense taps to look ahead
        return W, 1
    tied = coef[:, :, nd:].reshape(*coef.shape[:2], -1, B)
    if not (tied == tied[..., :1]).all():
        return W, 1
    return nd, B


# ------------------------------------------------------------------------------------------ tapped delays
class _TappedDelayStepper:
    """Ring buffers shared by the tapped-delay estimators: the last ``max(input_delays)`` inputs and the last
    ``max(feedback_delays)`` outputs fed back; outputs are NaN until every input tap exists."""

    def __init__(self, est: Any, n_envs: int, y_init: float) -> None:
        est._check_is_fitted()
        self.n_envs, self.n_sensors = int(n_envs), int(est.n_inputs_)
        self.lag_steps = int(est.lag_steps_)
        self.du = np.asarray(est._input_delays())
        self.dy = np.asarray(est._feedback_delays(), dtype=np.int64)
        self.k0 = int(self.du.max())
        self.y_init = float(y_init)
        self._u = np.zeros((self.n_envs, self.k0 + 1, self.n_sensors))  # newest last
        self._y = np.full((self.n_envs, max(1, int(self.dy.max()) if self.dy.size else 1)), self.y_init)
        self._k = np.zeros(self.n_envs, dtype=np.int64)

    def reset(self, mask: np.ndarray | None = None) -> None:
        i = _mask_idx(mask, self.n_envs)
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


class ARXStepper(_TappedDelayStepper):
    """:class:`~estimators.arx.ARXEstimator` closed loop: ``y_k = Σ b_d u[k−d] + c + Σ a_i y[k−i]``."""

    def __init__(self, est: Any, n_envs: int) -> None:
        super().__init__(est, n_envs, est.y_init_)
        self.b = np.asarray(est.b_, dtype=np.float64)  # (n_du, n_in)
        self.a = np.asarray(est.a_, dtype=np.float64)
        self.c = float(est.c_)

    def step(self, u_k: np.ndarray) -> np.ndarray:
        taps, fb = self._push(_check_u(u_k, self.n_envs, self.n_sensors))
        with np.errstate(over="ignore", invalid="ignore"):
            y = np.einsum("ndi,di->n", taps, self.b) + self.c + fb @ self.a
        return self._feed_back(y)


class MLPStepper(_TappedDelayStepper):
    """:class:`~estimators.narx.NARXEstimator` / :class:`~estimators.bp.BPEstimator` closed loop in NumPy."""

    def __init__(self, est: Any, n_envs: int) -> None:
        super().__init__(est, n_envs, est.y_init_)  # y_init in scaled units
        net = est.network_
        n_layers = len(net) // 2
        self._layers = [
            (
                net[f"layers.{i}.weight"].detach().numpy().astype(np.float64).T.copy(),
                net[f"layers.{i}.bias"].detach().numpy().astype(np.float64).copy(),
            )
            for i in range(n_layers)
        ]
        n_u = len(self.du) * self.n_sensors
        w0, b0 = self._layers[0]
        self._w0u, self._w0y, self._b0 = w0[:n_u], w0[n_u:], b0
        self._act = scipy.special.expit if est.activation == "logsig" else np.tanh
        self._xs, self._ys = est.x_scaler_, est.y_scaler_

    def step(self, u_k: np.ndarray) -> np.ndarray:
        taps, fb = self._push(self._xs.transform(_check_u(u_k, self.n_envs, self.n_sensors)))
        z = taps.reshape(self.n_envs, -1) @ self._w0u + self._b0  # delay-major
        with np.errstate(over="ignore", invalid="ignore"):
            if self.dy.size:
                z = z + fb @ self._w0y
            if len(self._layers) == 1:
                out = z[:, 0]
            else:
                a = self._act(z)
                for w, b in self._layers[1:-1]:
                    a = self._act(a @ w + b)
                w, b = self._layers[-1]
                out = (a @ w + b)[:, 0]
        est = self._feed_back(out)
        return np.where(np.isnan(est), np.nan, self._ys.inverse_transform(out))


# ------------------------------------------------------------------------------------------------- fallback
class SlidingWindowStepper:
    """Any estimator with ``predict``: keeps the newest ``window`` samples and re-runs ``predict`` on them
    every step (zero input before the first sample). Slow — O(window) per step and env."""

    def __init__(self, est: Any, n_envs: int, n_sensors: int, window: int = 400) -> None:
        warnings.warn(
            f"{type(est).__name__} has no streaming form; RoadEstimate steps re-run predict over a "
            f"{window}-sample window each step (slow)",
            stacklevel=3,
        )
        self.est = est
        self.n_envs, self.n_sensors = int(n_envs), int(n_sensors)
        self.lag_steps = estimator_lag_steps(est)
        self.window = max(int(window), self.lag_steps + 2)
        self._buf = np.zeros((self.n_envs, self.window, self.n_sensors))

    def reset(self, mask: np.ndarray | None = None) -> None:
        self._buf[_mask_idx(mask, self.n_envs)] = 0.0

    def step(self, u_k: np.ndarray) -> np.ndarray:
        u = _check_u(u_k, self.n_envs, self.n_sensors)
        self._buf[:, :-1] = self._buf[:, 1:]
        self._buf[:, -1] = u
        out = np.empty(self.n_envs)
        for i in range(self.n_envs):
            out[i] = np.asarray(self.est.predict(self._buf[i]))[self.window - 1 - self.lag_steps]
        return out


def stepper(est: Any, n_envs: int = 1, n_sensors: int | None = None) -> EstimatorStepper:
    """The streaming form of ``est`` for ``n_envs`` environments (see the module docstring)."""
    own = getattr(est, "stepper", None)
    if callable(own):
        return own(n_envs)
    name = type(est).__name__
    if name == "KalmanRoadEstimator":
        return KalmanStepper(est, n_envs)
    if name == "WienerEstimator" or (hasattr(est, "coef_") and hasattr(est, "_layout")):
        return FIRStepper(est, n_envs)
    if name == "ARXEstimator":
        return ARXStepper(est, n_envs)
    if hasattr(est, "network_") and hasattr(est, "x_scaler_"):
        return MLPStepper(est, n_envs)
    if not hasattr(est, "predict"):
        raise TypeError(f"{name} has no predict(); cannot build a streaming estimator from it")
    if n_sensors is None:
        sensors = estimator_sensors(est)
        if sensors is None:
            raise ValueError(f"{name} does not name its sensors: pass n_sensors")
        n_sensors = len(sensors)
    return SlidingWindowStepper(est, n_envs, n_sensors)
