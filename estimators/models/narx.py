"""NARX network road estimator (the paper's method; see ``docs/protocols.md``).

The network maps tapped delays of the inputs and of its own output to the target,

    ŝ(k) = W₂ · f(W₁ · [u(k−d_u) for d_u in input_delays, s(k−d_y) for d_y in feedback_delays] + b₁) + b₂,

one or more hidden layers with ``f`` = logsig (``1 / (1 + e^{−x})``, the paper's choice) or tanh and a linear
output — MATLAB ``narxnet``. ``s`` is the target series; with a lag ``L`` it is ``s(k) = y(k − L)``.

* **open loop** (series-parallel, the paper's protocol): the true past targets are fed back — used for
  training (``training="open_loop"``) and by :meth:`NARXEstimator.predict_open_loop`.
* **closed loop** (parallel, deployable): the network's own past estimates are fed back —
  :meth:`NARXEstimator.predict`, and ``training="closed_loop"``, which first trains in open loop and then
  refines the weights on the closed-loop (simulation) error, with the Jacobian taken through the whole
  recurrent rollout.

Scaling and the shared training machinery: :mod:`estimators.models.neural`; the network itself:
:mod:`estimators.models.mlp`.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import scipy.linalg
import torch

from estimators.training import AdamResult, LMResult, adam, levenberg_marquardt

from .mlp import DTYPE, activation_function, forward_from_net_input, mlp_jacobian, numpy_layers
from .neural import NeuralTappedDelayEstimator
from .records import delay_rows, split_validation
from .scaling import scale, unscale

__all__ = ["NARXEstimator"]

TRAININGS = ("open_loop", "closed_loop")


class _ClosedLoopData:
    """Scaled records laid out for batched recurrent rollouts.

    Step ``j`` of record ``r`` is time ``k = k0 + j`` with ``k0 = max(input_delays)``; ``xu[r, j]`` are its
    input taps, ``target[r, j] = y_s[k − L]`` where that exists (``valid``). Shorter records are zero-padded
    at the end; padding never influences earlier steps (causality) and is masked out.
    """

    def __init__(
        self,
        us_s: list[np.ndarray],
        ys_s: list[np.ndarray] | None,
        input_delays: tuple[int, ...],
        lag: int,
    ) -> None:
        self.k0 = max(input_delays)
        self.lengths = [len(u) - self.k0 for u in us_s]
        b, k_max = len(us_s), max(self.lengths)
        n_u = len(input_delays) * us_s[0].shape[1]
        xu = np.zeros((b, k_max, n_u))
        target = np.zeros((b, k_max))
        valid = np.zeros((b, k_max), dtype=bool)
        for r, u in enumerate(us_s):
            steps = np.arange(self.k0, len(u))
            xu[r, : len(steps)] = delay_rows(u, input_delays, steps)
            if ys_s is not None:
                ok = steps - lag >= 0
                target[r, : len(steps)][ok] = ys_s[r][steps[ok] - lag]
                valid[r, : len(steps)] = ok
        self.xu = torch.as_tensor(xu, dtype=DTYPE)
        self.target = torch.as_tensor(target, dtype=DTYPE)
        self.valid = torch.as_tensor(valid)


def _rollout(
    params: dict[str, torch.Tensor],
    xu: torch.Tensor,
    state: torch.Tensor,
    feedback_delays: tuple[int, ...],
    activation: str,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Closed-loop simulation over ``K`` steps for a batch of records.

    Parameters
    ----------
    xu
        Scaled input taps, ``(B, K, n_u)``.
    state
        The last ``max(feedback_delays)`` outputs before the first step, oldest first, ``(B, m)``.

    Returns
    -------
    outputs : (B, K)
        Scaled network outputs.
    state : (B, m)
        The state after the last step, to continue the rollout.
    """
    pairs = [(params[f"layers.{i}.weight"], params[f"layers.{i}.bias"]) for i in range(len(params) // 2)]
    m = state.shape[1]
    n_u = xu.shape[2]
    w0, b0 = pairs[0]
    zu = torch.matmul(xu, w0[:, :n_u].T) + b0  # input part of the first layer, all steps
    w_fb = w0[:, n_u:].T
    cols = torch.as_tensor([m - d for d in feedback_delays])
    act = activation_function(activation)
    outs = []
    for k in range(xu.shape[1]):
        o = forward_from_net_input(zu[:, k] + state[:, cols] @ w_fb, pairs[1:], act)
        state = torch.cat([state[:, 1:], o[:, None]], dim=1)
        outs.append(o)
    return torch.stack(outs, dim=1), state


def _rollout_numpy(
    params: dict[str, torch.Tensor],
    xu: np.ndarray,
    state: np.ndarray,
    feedback_delays: tuple[int, ...],
    activation: str,
) -> np.ndarray:
    """:func:`_rollout` without gradients, in NumPy: returns the outputs ``(B, K)``.

    The time loop is inherently sequential; NumPy's per-call overhead on these tiny arrays is about a third of
    torch's (measured 5 ms vs 17-30 ms for 850 steps), and prediction, the LM closed loop and validation need
    no autograd. The tests check that both rollouts agree.
    """
    layers = numpy_layers(params)
    act = activation_function(activation, numpy=True)
    b, k_steps, n_u = xu.shape
    m = state.shape[1]
    w0, b0 = layers[0]
    zu = xu @ w0[:, :n_u].T + b0
    w_fb = w0[:, n_u:].T
    cols = np.asarray([m - d for d in feedback_delays])
    buf = np.empty((b, m + k_steps))
    buf[:, :m] = state
    with np.errstate(over="ignore", invalid="ignore"):  # an unstable linear network may overflow: inf/NaN out
        for k in range(k_steps):
            buf[:, m + k] = forward_from_net_input(zu[:, k] + buf[:, k + cols] @ w_fb, layers[1:], act)
    return buf[:, m:]


class _ClosedLoopObjective:
    """Residuals, Jacobian and validation error of the closed-loop rollout, sharing one cached rollout.

    The Jacobian is exact through the recurrence (forward sensitivities, as MATLAB's ``fpderiv`` for dynamic
    networks): with ``J_k = ∂g/∂θ`` and ``c_{k,d} = ∂g/∂ŝ_{k−d}`` of the network ``g`` at the rolled-out
    regressors, the total derivative obeys ``S_k = J_k + Σ_d c_{k,d} S_{k−d}``. That is one lower-triangular
    banded linear system ``(I − C) S = J`` over all steps of all records, solved by
    ``scipy.linalg.solve_banded`` instead of a Python loop.
    """

    def __init__(
        self,
        data: _ClosedLoopData,
        train_mask: torch.Tensor,
        val_mask: torch.Tensor,
        feedback_delays: tuple[int, ...],
        activation: str,
        y_init: float,
    ) -> None:
        self.data = data
        self.train_mask, self.val_mask = train_mask, val_mask
        self.delays = feedback_delays
        self.m = max(feedback_delays)
        self.activation = activation
        self.state0 = torch.full((data.xu.shape[0], self.m), y_init, dtype=DTYPE)
        self.xu_np = data.xu.numpy()
        self._key: list[torch.Tensor] | None = None
        self._outs: torch.Tensor | None = None
        b, k = data.target.shape
        steps = torch.arange(k)
        self.fb_index = self.m + steps[:, None] - torch.as_tensor(feedback_delays)[None, :]  # (K, n_fb)
        # Band entries exist only where the fed-back output lies inside the record (not the initial state).
        self.fb_inside = (steps[:, None] >= torch.as_tensor(feedback_delays)[None, :]).expand(b, k, -1)

    def outputs(self, params: dict[str, torch.Tensor]) -> torch.Tensor:
        key = list(params.values())
        if self._key is None or not all(torch.equal(a, c) for a, c in zip(key, self._key, strict=True)):
            outs = _rollout_numpy(params, self.xu_np, self.state0.numpy(), self.delays, self.activation)
            self._outs = torch.from_numpy(outs)
            self._key = [v.clone() for v in key]
        return self._outs

    def residuals(self, params: dict[str, torch.Tensor]) -> torch.Tensor:
        return (self.outputs(params) - self.data.target)[self.train_mask]

    def val_perf(self, params: dict[str, torch.Tensor]) -> float:
        err = (self.outputs(params) - self.data.target)[self.val_mask]
        return float(torch.mean(err**2))

    def jacobian(self, params: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        outs = self.outputs(params)
        b, k = outs.shape
        fb = torch.cat([self.state0, outs], dim=1)[:, self.fb_index]  # (B, K, n_fb) fed-back values
        x = torch.cat([self.data.xu, fb], dim=2).reshape(b * k, -1)
        _, j_local, dx = mlp_jacobian(params, x, self.activation, input_grad=True)
        coupling = (dx[:, -len(self.delays) :].reshape(b, k, -1) * self.fb_inside).reshape(b * k, -1).numpy()
        band = np.zeros((self.m + 1, b * k))
        band[0] = 1.0
        for i, d in enumerate(self.delays):
            band[d, : b * k - d] = -coupling[d:, i]  # A[j + d, j] = −c_{j+d, d}
        sens = scipy.linalg.solve_banded((self.m, 0), band, j_local.numpy(), check_finite=False)
        rows = self.train_mask.reshape(-1)
        return (outs - self.data.target)[self.train_mask], torch.as_tensor(sens[rows.numpy()])


class NARXEstimator(NeuralTappedDelayEstimator):
    """NARX neural network estimator of a target series (e.g. the front-left road) from input channels.

    Parameters
    ----------
    input_delays
        Delays [samples] of the input taps; 0 (the current sample) is allowed. Paper: ``(1, 2)``.
    feedback_delays
        Delays [samples, >= 1] of the fed-back output. Paper: ``(1, 2)``.
    hidden_sizes
        Neurons per hidden layer. Paper: one layer (its size is not given; 10 is MATLAB's default).
    activation
        Hidden transfer function: ``"logsig"`` (paper) or ``"tanh"``. The output layer is linear.
    training
        ``"open_loop"`` (series-parallel, the paper) or ``"closed_loop"`` (open-loop training, then refinement
        on the closed-loop simulation error through the whole rollout).
    trainer
        ``"lm"`` (Levenberg–Marquardt, MATLAB ``trainlm``; float64, full-batch) or ``"adam"`` (mini-batch; for
        large datasets).
    epochs
        Maximum epochs per training phase.
    validation_fraction
        Share of the data held out for early stopping (0 disables it).
    validation_split
        ``"random"`` rows (MATLAB ``dividerand``), ``"tail"`` (the end of each record) or ``"auto"``: random
        for open-loop training, tail for closed-loop training (a rollout needs contiguous data).
    patience
        Validation failures in a row before stopping (MATLAB ``max_fail``).
    seed
        Seeds the initial weights, the validation split and Adam's shuffling.
    init
        ``"nguyen_widrow"`` (MATLAB's default) or ``"uniform01"`` (the paper's "random in [0, 1]").
    sensors
        Names of the input channels, in column order; stored with the model and checked against the input
        width.
    dt
        Sample interval [s]; needed when ``lag_s > 0``.
    lag_s
        Estimation lag [s]: at time ``t`` the network estimates the target at ``t − lag_s``. :meth:`predict`
        aligns the estimates with the input's time axis; the last ``lag_s`` seconds are NaN.
    learning_rate
        Adam step size.
    batch_size
        Adam batch: rows for open-loop training (default 256); records for closed-loop training (default 8),
        whose open-loop warm start then uses 256 rows.
    tbptt_steps
        Adam closed loop: steps per truncated back-propagation chunk (``None`` = whole records).
    progress
        Show tqdm progress bars while training.

    Attributes
    ----------
    n_inputs_ : int
        Input channels seen in ``fit``.
    lag_steps_ : int
        ``lag_s / dt`` [samples].
    network_ : dict of str to Tensor
        Weights (``layers.{i}.weight`` / ``.bias``, as an ``nn.Sequential`` of ``nn.Linear``), float64.
    x_scaler_, y_scaler_ : sklearn.preprocessing.MinMaxScaler
        Input and target scaling.
    y_init_ : float
        Scaled value the closed-loop feedback starts from: the training targets' mean.
    training_results_ : dict
        ``"open_loop"`` (and ``"closed_loop"``) :class:`~estimators.training.LMResult` or ``AdamResult``.

    Notes
    -----
    Closed-loop :meth:`predict` needs no target: its feedback taps before the first estimate hold ``y_init_``.
    Outputs exist from the first step whose input taps exist (``max(input_delays)``); earlier positions are
    NaN.
    """

    def __init__(
        self,
        input_delays: tuple[int, ...] = (1, 2),
        feedback_delays: tuple[int, ...] = (1, 2),
        hidden_sizes: tuple[int, ...] = (10,),
        activation: str = "logsig",
        training: str = "open_loop",
        trainer: str = "lm",
        epochs: int = 1000,
        validation_fraction: float = 0.15,
        validation_split: str = "auto",
        patience: int = 6,
        seed: int = 0,
        init: str = "nguyen_widrow",
        sensors: tuple[str, ...] | None = None,
        dt: float | None = None,
        lag_s: float = 0.0,
        learning_rate: float = 1e-3,
        batch_size: int | None = None,
        tbptt_steps: int | None = None,
        progress: bool = False,
    ) -> None:
        self.input_delays = input_delays
        self.feedback_delays = feedback_delays
        self.hidden_sizes = hidden_sizes
        self.activation = activation
        self.training = training
        self.trainer = trainer
        self.epochs = epochs
        self.validation_fraction = validation_fraction
        self.validation_split = validation_split
        self.patience = patience
        self.seed = seed
        self.init = init
        self.sensors = sensors
        self.dt = dt
        self.lag_s = lag_s
        self.learning_rate = learning_rate
        self.batch_size = batch_size
        self.tbptt_steps = tbptt_steps
        self.progress = progress

    def _training_mode(self) -> str:
        return self._choice("training", self.training, TRAININGS)

    def _validate_params(self) -> None:
        self._training_mode()
        super()._validate_params()

    # ---- closed-loop training ------------------------------------------------------------------------------
    def _closed_loop_masks(
        self, data: _ClosedLoopData, rng: np.random.Generator
    ) -> tuple[torch.Tensor, torch.Tensor]:
        counts = data.valid.sum(dim=1).tolist()
        val_rows = split_validation(counts, float(self.validation_fraction), self._split_mode(), rng)
        val = torch.zeros_like(data.valid)
        val[data.valid] = torch.as_tensor(val_rows)
        return data.valid & ~val, val

    def _train_closed_loop(
        self,
        params: dict[str, torch.Tensor],
        us_s: list[np.ndarray],
        ys_s: list[np.ndarray],
        rng: np.random.Generator,
    ) -> LMResult | AdamResult:
        delays = self.feedback_delays_
        data = _ClosedLoopData(us_s, ys_s, self.input_delays_, self.lag_steps_)
        train, val = self._closed_loop_masks(data, rng)
        has_val = bool(val.any())
        if self.trainer == "lm":
            objective = _ClosedLoopObjective(data, train, val, delays, self.activation, self.y_init_)
            return levenberg_marquardt(
                objective.residuals,
                params,
                jacobian_fn=objective.jacobian,
                val_fn=objective.val_perf if has_val else None,
                epochs=self.epochs,
                max_fail=self.patience,
                progress=self.progress,
            )
        m = max(delays)
        act = self.activation
        y_init = self.y_init_
        chunk = self.tbptt_steps

        def loss_fn(p: dict[str, torch.Tensor], idx: np.ndarray) -> Iterator[torch.Tensor]:
            i = torch.as_tensor(idx)
            used = torch.nonzero(train[i].any(dim=0))
            if len(used) == 0:
                return
            end = int(used[-1]) + 1  # the rollout stops after the last training target of the batch
            xu, tgt, mask = data.xu[i, :end], data.target[i, :end], train[i, :end]
            state = torch.full((len(idx), m), y_init, dtype=DTYPE)
            step = chunk or end
            for s in range(0, end, step):
                outs, state = _rollout(p, xu[:, s : s + step], state, delays, act)
                state = state.detach()
                msk = mask[:, s : s + step]
                if bool(msk.any()):
                    yield torch.mean((outs - tgt[:, s : s + step])[msk] ** 2)

        xu_np, val_np, target_np = data.xu.numpy(), val.numpy(), data.target.numpy()

        def val_fn(p: dict[str, torch.Tensor]) -> float:
            weights = {k: v.detach() for k, v in p.items()}
            outs = _rollout_numpy(weights, xu_np, np.full((len(us_s), m), y_init), delays, act)
            return float(np.mean((outs - target_np)[val_np] ** 2))

        return adam(
            loss_fn,
            params,
            len(us_s),
            val_fn=val_fn if has_val else None,
            epochs=self.epochs,
            batch_size=self.batch_size or 8,
            learning_rate=float(self.learning_rate),
            patience=self.patience,
            seed=int(rng.integers(2**31)),
            progress=self.progress,
        )

    # ---- prediction ----------------------------------------------------------------------------------------
    def _simulate(self, us: list[np.ndarray]) -> list[np.ndarray]:
        data = _ClosedLoopData([scale(self.x_scaler_, u) for u in us], None, self.input_delays_, 0)
        state = np.full((len(us), max(self.feedback_delays_)), self.y_init_)
        outs = _rollout_numpy(self.network_, data.xu.numpy(), state, self.feedback_delays_, self.activation)
        outs = unscale(self.y_scaler_, outs)
        result = []
        for r, u in enumerate(us):
            s = np.full(len(u), np.nan)
            s[data.k0 :] = outs[r, : data.lengths[r]]
            result.append(s)
        return result

    def _one_step(self, us: list[np.ndarray], ys: list[np.ndarray]) -> list[np.ndarray]:
        return self._static_outputs(us, ys)
