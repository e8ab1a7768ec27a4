"""Deployable neural road estimator: the long-window linear (Wiener) filter plus a causal neural residual.

At input sample ``k`` the linear filter :class:`~estimators.models.wiener.WienerEstimator` gives ``w[k]``, its
estimate of the front-left road at ``k − L`` (``L`` the lag in samples). A causal temporal convolutional
network (TCN, :class:`torch.nn.Conv1d` with dilations ``K⁰ … K^(n_layers−1)``; receptive field
``1 + (K − 1)(Kⁿ − 1)/(K − 1)`` samples, 21.9 s for the defaults) reads per-sample features up to ``k`` and adds a
correction scaled by the running RMS ``s_w[k]`` of the linear estimate::

    ŷ[k − L] = w[k] + s_w[k] · r[k],    r = TCN(f[… k])

The features ``f`` are scale-free: each acceleration channel and ``w`` divided by its own running RMS
(exponential average of the square over ``rms_tau_s``, started at the record's first sample), the log of those
running RMS values (centred on the training data: they tell the network the road's amplitude, which is what
makes a bump stop or a lifting wheel act), the running skewness and excess kurtosis of each acceleration (over
``5 · rms_tau_s``: both are zero for a linear car on a Gaussian road, so they tell the network whether the car
it is on behaves nonlinearly — the asymmetric damper skews the body acceleration, the stops make it peaky), and the normalised speed where a ``"speed"`` column exists. The last
layer starts at zero, so before training the estimator *is* the linear filter — on the linear car, where the
linear filter is optimal, the residual has nothing to learn. It is trained with Adam on exactly the scored
quantity: the error after the causal 30 m high-pass of :mod:`estimators.band`, per record normalised by the
variance of its band-passed road (every class counts equally).

Why this shape (``docs/neural.md``): a NARX fed back its own estimates scores R ≈ 0.06 at P2, and a network
that has to rediscover the 12 s linear filter from data needs far more data and time than the < 10 min budget;
a residual on top of the optimal linear estimate only has to learn what the nonlinear car adds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from estimators.band import highpass_time

from .base import RoadEstimator, check_sensors, torch_single_thread
from .records import restore_form
from .running import FEATURE_CLIP, SHAPE_TAU_FACTOR, running_mean, running_rms
from .tcn import ResidualTCN, band_loss
from .wiener import SPEED_CENTER, SPEED_HALF_RANGE, WienerEstimator, linear_part

__all__ = ["NeuralResidualEstimator", "ResidualTCN"]


class NeuralResidualEstimator(RoadEstimator):
    """Long-window linear filter plus a causal neural (TCN) residual, at a stated lag (module docstring).

    Parameters
    ----------
    sensors : tuple of str
        Channel names of the columns of ``u``; a ``"speed"`` column [m/s] is a feature and schedules the linear
        filter as in :class:`~estimators.models.wiener.WienerEstimator`.
    lag_s : float
        Estimation lag [s] (a whole number of samples).
    linear : dict or None
        Settings of the linear part (:class:`WienerEstimator` keywords other than sensors, lag and dt).
    channels, n_layers, kernel_size : int
        TCN width, depth and kernel (dilation ``kernel_size**i`` in layer ``i``).
    rms_tau_s : float
        Time constant of the running RMS [s].
    epochs, batch_size : int
        Adam passes over the records and records per step.
    learning_rate : float
        Adam step size at the first epoch (cosine decay to zero over ``epochs``).
    random_state : int
        Seed of the initial weights and the record order.
    dt : float
        Sample interval [s].

    Attributes
    ----------
    linear_ : WienerEstimator
        The fitted linear part.
    net_ : ResidualTCN
        The residual network (float64 for inference).
    log_center_ : ndarray, shape (n_scaled,)
        Mean log running RMS of the accelerations and of ``w`` on the training data.
    loss_curve_ : list of float
        Mean normalised band loss per epoch.
    """

    _fitted_marker = "net_"

    def __init__(
        self,
        sensors: tuple[str, ...] = ("heave_acc", "pitch_acc"),
        lag_s: float = 0.0,
        linear: dict[str, Any] | None = None,
        channels: int = 8,
        n_layers: int = 7,
        kernel_size: int = 3,
        rms_tau_s: float = 2.0,
        epochs: int = 20,
        batch_size: int = 8,
        learning_rate: float = 3e-3,
        random_state: int = 0,
        dt: float = 0.01,
    ) -> None:
        self.sensors = sensors
        self.lag_s = lag_s
        self.linear = linear
        self.channels = channels
        self.n_layers = n_layers
        self.kernel_size = kernel_size
        self.rms_tau_s = rms_tau_s
        self.epochs = epochs
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.random_state = random_state
        self.dt = dt

    # ------------------------------------------------------------------ settings
    def _validate_params(self) -> None:
        check_sensors(self.sensors, allow_none=False)
        for name in ("channels", "n_layers", "kernel_size", "epochs", "batch_size"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if self.kernel_size < 2:
            raise ValueError(f"kernel_size must be >= 2, got {self.kernel_size!r}")
        if not (np.isfinite(self.rms_tau_s) and self.rms_tau_s > 0):
            raise ValueError(f"rms_tau_s must be a finite number > 0 [s], got {self.rms_tau_s!r}")
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate!r}")
        self.make_linear()._layout()

    def make_linear(self) -> WienerEstimator:
        """An unfitted linear part with this estimator's sensors, lag, dt and ``linear`` settings."""
        return linear_part(self.sensors, self.lag_s, self.dt, self.linear)

    @property
    def _acc_cols(self) -> list[int]:
        return [i for i, s in enumerate(self.sensors) if s != "speed"]

    @property
    def _speed_col(self) -> int | None:
        return list(self.sensors).index("speed") if "speed" in self.sensors else None

    def _n_features(self) -> int:
        return 2 * (len(self._acc_cols) + 1) + 2 * len(self._acc_cols) + (self._speed_col is not None)

    def _new_net(self) -> ResidualTCN:
        torch.manual_seed(int(self.random_state))
        return ResidualTCN(self._n_features(), int(self.channels), int(self.n_layers), int(self.kernel_size))

    # ------------------------------------------------------------------ features
    def _linear_stream(self, u: np.ndarray) -> np.ndarray:
        """The linear part's estimate at every input sample ``k`` (of the road at ``k − L``), with zero input
        before the record (as its stepper): (n, T)."""
        return self.linear_.stream_batch(u)

    def _features(self, u: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Features (n, n_f, T), the running RMS of ``w`` (n, T) and the raw log RMS (n, n_scaled, T)."""
        a = float(np.exp(-float(self.dt) / float(self.rms_tau_s)))
        sig = np.concatenate([u[:, :, self._acc_cols].transpose(0, 2, 1), w[:, None]], axis=1)
        rms = running_rms(sig, a)
        logs = np.log(rms)
        center = getattr(self, "log_center_", None)
        c = np.zeros(sig.shape[1]) if center is None else center
        z = np.clip(sig / rms, -FEATURE_CLIP, FEATURE_CLIP)
        parts = [z, np.clip(logs - c[None, :, None], -FEATURE_CLIP, FEATURE_CLIP)]
        # running skewness and excess kurtosis of the accelerations: zero for the linear car on a Gaussian road
        b = float(np.exp(-float(self.dt) / (SHAPE_TAU_FACTOR * float(self.rms_tau_s))))
        za = z[:, :-1]
        parts += [
            np.clip(running_mean(za**3, b), -FEATURE_CLIP, FEATURE_CLIP),
            np.clip(running_mean(za**4, b) - 3.0, -FEATURE_CLIP, FEATURE_CLIP),
        ]
        if self._speed_col is not None:
            parts.append((u[:, None, :, self._speed_col] - SPEED_CENTER) / SPEED_HALF_RANGE)
        return np.concatenate(parts, axis=1), rms[:, -1], logs

    # ------------------------------------------------------------------ fitting
    def fit(
        self,
        u: Any,
        y: Any,
        speed: Any = None,
        *,
        base: WienerEstimator | None = None,
        callback: Any = None,
        warm_start: dict[str, Any] | None = None,
    ) -> NeuralResidualEstimator:
        """Fit the linear part (or take the fitted ``base``) and train the residual on records ``u`` and
        front-left road ``y`` [m]; ``speed`` [m/s] per record where there is no ``"speed"`` column (the band
        filter needs it). ``callback(epoch, est, optimizer)`` runs after every epoch (checkpoints);
        ``warm_start`` (``{"net", "optimizer", "epoch", "log_center", "loss_curve"}``) resumes. Returns self."""
        self._validate_params()
        us, ys, _ = self._check_fit_data(u, y, len(self.sensors))
        if base is None:
            base = self.make_linear().fit(us, ys, speed)
        else:
            want = self.make_linear().get_params()
            if base.get_params() != want:
                raise ValueError(
                    f"base settings {base.get_params()} differ from this estimator's linear part {want}"
                )
            base._check_is_fitted()
        self.linear_, self.lag_steps_ = base, base.lag_steps_
        self.n_features_in_ = len(self.sensors)
        speeds = base._record_speeds(us, self._speed_col, speed)
        data = self._training_tensors(us, ys, speeds, warm_start)
        self.net_ = self._new_net()
        opt = torch.optim.Adam(self.net_.parameters(), lr=float(self.learning_rate))
        start, self.loss_curve_ = 0, []
        if warm_start is not None:
            self.net_.load_state_dict(warm_start["net"])
            opt.load_state_dict(warm_start["optimizer"])
            start, self.loss_curve_ = int(warm_start["epoch"]), list(warm_start["loss_curve"])
        rng = np.random.default_rng(int(self.random_state))
        with torch_single_thread():
            for epoch in range(int(self.epochs)):
                order = rng.permutation(len(us))  # drawn every epoch so a resumed run sees the same order
                if epoch < start:
                    continue
                for group in opt.param_groups:  # cosine decay, a function of the epoch (resumable)
                    group["lr"] = (
                        float(self.learning_rate) * 0.5 * (1.0 + np.cos(np.pi * epoch / int(self.epochs)))
                    )
                losses = []
                for b in range(0, len(order), int(self.batch_size)):
                    idx = torch.as_tensor(order[b : b + int(self.batch_size)])
                    loss = band_loss(self.net_, *(t[idx] for t in data))
                    opt.zero_grad()
                    loss.backward()
                    opt.step()
                    losses.append(float(loss.detach()))
                self.loss_curve_.append(float(np.mean(losses)))
                if callback is not None:
                    callback(epoch + 1, self, opt)
        self.net_ = self.net_.double().eval()
        return self

    def _training_tensors(self, us, ys, speeds, warm_start) -> tuple[torch.Tensor, ...]:
        """Equal-length records -> features, output scale, band-passed target residual, band filter spectra,
        loss mask (float32 tensors)."""
        T = {r.shape[0] for r in us}
        if len(T) != 1:
            raise ValueError(f"training records must have equal lengths, got {sorted(T)}")
        u, y, L = np.stack(us), np.stack(ys), self.lag_steps_
        W = self.linear_.n_taps_
        if u.shape[1] - L <= W + 1:
            raise ValueError(
                f"records of {u.shape[1]} samples are too short for a window of {W} samples + lag"
            )
        w = self._linear_stream(u)
        _, _, logs = self._features(u, w)
        self.log_center_ = (
            np.asarray(warm_start["log_center"], float) if warm_start is not None else logs.mean(axis=(0, 2))
        )
        f, s_w, _ = self._features(u, w)
        n = u.shape[1] - L
        tgt, h = np.empty((len(us), n)), np.zeros((len(us), n))
        imp = np.zeros(n)
        imp[0] = 1.0
        for i, v in enumerate(speeds):
            h[i] = highpass_time(imp, v, float(self.dt))
            tgt[i] = highpass_time(y[i, :n] - w[i, L:], v, float(self.dt))
        norm = 1.0 / np.array(
            [np.var(highpass_time(y[i, W:n], v, float(self.dt))) for i, v in enumerate(speeds)]
        )
        mask = np.zeros((len(us), n))
        mask[:, W:] = norm[:, None] / (n - W)
        H = np.fft.rfft(h, 2 * n)
        arrays = (f, s_w[:, L:], tgt, H.real, H.imag, mask)
        return tuple(torch.as_tensor(a, dtype=torch.float32) for a in arrays)

    # ------------------------------------------------------------------ inference
    def predict(self, u: Any) -> np.ndarray | list[np.ndarray]:
        """Front-left road estimate [m] aligned with the input: element ``p`` estimates the road at sample
        ``p``; the linear part's first window and the last ``lag_s / dt`` samples are NaN.

        ``u``: ``(T, n_sensors)`` SI signals, a list of such records, or ``(n_records, T, n_sensors)``.
        """
        self._check_is_fitted()
        us, form = self._check_inputs(u, len(self.sensors))
        outs = [self.predict_batch(rec[None])[0] for rec in us]
        return restore_form(outs, form)

    def predict_batch(self, u: np.ndarray) -> np.ndarray:
        """:meth:`predict` for equal-length records ``(n_records, T, n_sensors)`` in one pass."""
        self._check_is_fitted()
        us, form = self._check_inputs(u, len(self.sensors))
        if form == "list":
            raise ValueError(
                "predict_batch needs equal-length records as one (n_records, T, n_sensors) array"
            )
        u = np.stack(us)
        w = self._linear_stream(u)
        f, s_w, _ = self._features(u, w)
        with torch.no_grad(), torch_single_thread():
            r = self.net_(torch.from_numpy(f)).numpy()
        est = w + s_w * r
        T, L, W = u.shape[1], self.lag_steps_, self.linear_.n_taps_
        out = np.full((u.shape[0], T), np.nan)
        out[:, : T - L] = est[:, L:]
        out[:, : max(0, W - 1 - L)] = np.nan
        return out

    def stepper(self, n_envs: int = 1) -> Any:
        """The streaming form (:class:`~estimators.streaming.tcn.ResidualStepper`)."""
        from estimators.streaming.tcn import ResidualStepper

        self._check_is_fitted()
        return ResidualStepper(self, n_envs)

    # ------------------------------------------------------------------ persistence
    def _get_state(self) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
        meta = {"n_train_samples": float(self.linear_.n_train_samples_), "loss_curve": list(self.loss_curve_)}
        tensors = {
            "linear_coef": torch.from_numpy(self.linear_.coef_),
            "log_center": torch.from_numpy(self.log_center_),
        }
        tensors.update({f"net.{k}": v.detach().clone() for k, v in self.net_.state_dict().items()})
        return meta, tensors

    def _set_state(self, meta: dict[str, Any], tensors: dict[str, torch.Tensor]) -> None:
        lin = self.make_linear()
        lin._set_state(
            {"n_inputs": len(self.sensors), "n_train_samples": meta["n_train_samples"]},
            {"coef": tensors["linear_coef"]},
        )
        lin.lag_steps_ = lin._layout().lag
        self.linear_ = lin
        self.n_features_in_ = len(self.sensors)
        self.log_center_ = self._check_shape(
            "log_center", tensors["log_center"].numpy().astype(np.float64), (len(self._acc_cols) + 1,)
        )
        net = self._new_net().double()
        net.load_state_dict({k[4:]: v for k, v in tensors.items() if k.startswith("net.")})
        self.net_ = net.eval()
        self.loss_curve_ = list(meta["loss_curve"])
