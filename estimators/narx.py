"""NARX network road estimator (the paper's method, DESIGN §7) and the shared neural-network machinery.

The network maps tapped delays of the inputs and of its own output to the target,

    ŝ(k) = W₂ · f(W₁ · [u(k−d_u) for d_u in input_delays, s(k−d_y) for d_y in feedback_delays] + b₁) + b₂,

one or more hidden layers with ``f`` = logsig (``1 / (1 + e^{−x})``, the paper's choice) or tanh and a linear
output — MATLAB ``narxnet``. ``s`` is the target series; with a lag ``L`` it is ``s(k) = y(k − L)``.

* **open loop** (series-parallel, the paper's protocol): the true past targets are fed back — used for
  training
  (``training="open_loop"``) and by :meth:`NARXEstimator.predict_open_loop`.
* **closed loop** (parallel, deployable): the network's own past estimates are fed back —
  :meth:`NARXEstimator.predict`,
  and ``training="closed_loop"``, which first trains in open loop and then refines the weights on the
  closed-loop (simulation) error, with the Jacobian taken through the whole recurrent rollout.

Inputs and target are scaled to [−1, 1] per channel as MATLAB's ``mapminmax`` (fitted on the data given to
``fit``); training residuals are in these scaled units (``trainlm`` with ``normalization='standard'``), which
makes ``min_grad`` and ``goal`` independent of the road's amplitude. Computations run in float64.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import scipy.linalg
import scipy.special
import torch

from .base import TappedDelayEstimator, _choice, delay_rows, split_validation
from .scaling import MinMaxScaler
from .training import AdamResult, LMResult, adam, levenberg_marquardt

__all__ = ["NARXEstimator", "init_mlp", "mlp_forward", "mlp_jacobian"]

ACTIVATIONS = ("logsig", "tanh")
TRAININGS = ("open_loop", "closed_loop")
TRAINERS = ("lm", "adam")
INITS = ("nguyen_widrow", "uniform01")
SPLITS = ("auto", "random", "tail")
_DTYPE = torch.float64
# Net-input range over which each transfer function is "active" (MATLAB's activeInputRange), for
# Nguyen–Widrow.
_ACTIVE_RANGE = {"logsig": (-4.0, 4.0), "tanh": (-2.0, 2.0)}
_OUTPUT_RANGE = {"logsig": (0.0, 1.0), "tanh": (-1.0, 1.0)}


# ------------------------------------------------------------------------------------------------------------
# Functional multilayer perceptron (parameters in a dict named like an ``nn.Sequential`` of ``nn.Linear``
# layers)


def _layer_names(n_layers: int) -> list[str]:
    return [f"layers.{i}.{kind}" for i in range(n_layers) for kind in ("weight", "bias")]


def _act(name: str, z: torch.Tensor) -> torch.Tensor:
    return torch.sigmoid(z) if name == "logsig" else torch.tanh(z)


def _act_slope(name: str, a: torch.Tensor) -> torch.Tensor:
    """Derivative of the transfer function expressed through its output ``a``."""
    return a * (1.0 - a) if name == "logsig" else 1.0 - a * a


def _nguyen_widrow(
    n_out: int, n_in: int, activation: str, input_range: tuple[float, float], rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    # MATLAB initnw: random unit-norm rows scaled by 0.7·S^(1/R), biases spread over the active range, then
    # the conversion from the layer's input range to [-1, 1].
    w = rng.uniform(-1.0, 1.0, (n_out, n_in))
    w /= np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-12)
    magnitude = 0.7 * n_out ** (1.0 / n_in)
    w *= magnitude
    b = magnitude * np.linspace(-1.0, 1.0, n_out) * np.sign(w[:, 0]) if n_out > 1 else np.zeros(1)
    lo, hi = _ACTIVE_RANGE[activation]
    w, b = 0.5 * (hi - lo) * w, 0.5 * (hi - lo) * b + 0.5 * (hi + lo)
    in_lo, in_hi = input_range
    gain = 2.0 / (in_hi - in_lo)
    b = w @ np.full(n_in, 1.0 - in_hi * gain) + b
    return w * gain, b


def init_mlp(
    n_in: int, hidden_sizes: tuple[int, ...], activation: str, init: str, rng: np.random.Generator
) -> dict[str, torch.Tensor]:
    """Initial weights of an MLP with ``n_in`` inputs, ``hidden_sizes`` and one linear output.

    ``"nguyen_widrow"`` (MATLAB's default ``initnw``): hidden layers by the Nguyen–Widrow rule for inputs in
    [−1, 1] (the first layer's inputs are ``mapminmax``-scaled; deeper layers see the previous layer's output
    range); the linear output layer uniform in [−1, 1] (MATLAB ``rands``). ``"uniform01"``: every weight and
    bias uniform in [0, 1], the paper's stated initialisation. All draws come from ``rng``.
    """
    params: dict[str, torch.Tensor] = {}
    sizes = (n_in, *hidden_sizes, 1)
    for i in range(len(sizes) - 1):
        fan_in, fan_out = sizes[i], sizes[i + 1]
        if init == "uniform01":
            w, b = rng.uniform(0.0, 1.0, (fan_out, fan_in)), rng.uniform(0.0, 1.0, fan_out)
        elif i < len(hidden_sizes):
            in_range = (-1.0, 1.0) if i == 0 else _OUTPUT_RANGE[activation]
            w, b = _nguyen_widrow(fan_out, fan_in, activation, in_range, rng)
        else:
            w, b = rng.uniform(-1.0, 1.0, (fan_out, fan_in)), rng.uniform(-1.0, 1.0, fan_out)
        params[f"layers.{i}.weight"] = torch.as_tensor(w, dtype=_DTYPE)
        params[f"layers.{i}.bias"] = torch.as_tensor(b, dtype=_DTYPE)
    return params


def mlp_forward(params: dict[str, torch.Tensor], x: torch.Tensor, activation: str) -> torch.Tensor:
    """Network output for rows ``x`` of shape ``(N, n_in)``; returns ``(N,)``."""
    n_layers = len(params) // 2
    a = x
    for i in range(n_layers - 1):
        a = _act(activation, torch.addmm(params[f"layers.{i}.bias"], a, params[f"layers.{i}.weight"].T))
    last = n_layers - 1
    return torch.addmm(params[f"layers.{last}.bias"], a, params[f"layers.{last}.weight"].T)[:, 0]


def mlp_jacobian(
    params: dict[str, torch.Tensor], x: torch.Tensor, activation: str, *, input_grad: bool = False
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """Output, per-row Jacobian w.r.t. the parameters, and optionally w.r.t. the inputs.

    Written out as backpropagation of each row's scalar output (what MATLAB's ``trainlm`` does) rather than
    ``torch.func.jacfwd`` / ``vmap(grad)``: identical values (see the tests) but about 60× / 7× faster here,
    which is what keeps a paper-sized Levenberg–Marquardt fit under a second.

    Returns
    -------
    out : (N,)
    jac : (N, P)
        Columns in the order of ``params`` (each tensor row-major), as
        :class:`~estimators.training.ParamLayout`.
    dx : (N, n_in) or None
        ``∂out/∂x`` per row.
    """
    n_layers = len(params) // 2
    n = x.shape[0]
    acts = [x]
    for i in range(n_layers - 1):
        acts.append(
            _act(
                activation, torch.addmm(params[f"layers.{i}.bias"], acts[-1], params[f"layers.{i}.weight"].T)
            )
        )
    last = n_layers - 1
    w_out = params[f"layers.{last}.weight"]
    out = torch.addmm(params[f"layers.{last}.bias"], acts[-1], w_out.T)[:, 0]
    blocks: list[torch.Tensor] = [acts[-1], torch.ones(n, 1, dtype=x.dtype)]
    delta = w_out.expand(n, -1)  # ∂out/∂(input of the output layer)
    for i in reversed(range(n_layers - 1)):
        delta = delta * _act_slope(activation, acts[i + 1])  # ∂out/∂(net input of layer i)
        blocks = [(delta[:, :, None] * acts[i][:, None, :]).reshape(n, -1), delta, *blocks]
        if i > 0 or input_grad:
            delta = delta @ params[f"layers.{i}.weight"]
    return out, torch.cat(blocks, dim=1), (delta if input_grad else None)


# ------------------------------------------------------------------------------------------------------------
# Shared neural tapped-delay estimator (NARX and BP)


class _NeuralEstimator(TappedDelayEstimator):
    """Scaling, initialisation and open-loop training shared by :class:`NARXEstimator` and ``BPEstimator``."""

    def _training_mode(self) -> str:
        return "open_loop"

    def _validate_params(self) -> None:
        self._validate_base_params()
        _choice("activation", self.activation, ACTIVATIONS)
        _choice("trainer", self.trainer, TRAINERS)
        _choice("init", self.init, INITS)
        _choice("validation_split", self.validation_split, SPLITS)
        try:
            sizes = tuple(self.hidden_sizes)
        except TypeError:
            sizes = (None,)
        if not all(isinstance(h, (int, np.integer)) and not isinstance(h, bool) and h >= 1 for h in sizes):
            raise ValueError(
                f"hidden_sizes must be a tuple of positive integers (neurons), got {self.hidden_sizes!r}"
            )
        for name in ("epochs", "patience", "seed"):
            value = getattr(self, name)
            if (
                not isinstance(value, (int, np.integer))
                or isinstance(value, bool)
                or value < (name == "patience")
            ):
                raise ValueError(f"{name} must be an integer >= {int(name == 'patience')}, got {value!r}")
        if not 0.0 <= float(self.validation_fraction) < 1.0:
            raise ValueError(f"validation_fraction must be in [0, 1), got {self.validation_fraction!r}")
        if not float(self.learning_rate) > 0.0:
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate!r}")
        for name in ("batch_size", "tbptt_steps"):
            value = getattr(self, name, None)
            if value is not None and (not isinstance(value, (int, np.integer)) or value < 1):
                raise ValueError(f"{name} must be None or an integer >= 1, got {value!r}")

    def _split_mode(self) -> str:
        if self.validation_split != "auto":
            return self.validation_split
        return "tail" if self._training_mode() == "closed_loop" else "random"

    # ---- fitting -------------------------------------------------------------------------------------------
    def _fit(self, us: list[np.ndarray], ys: list[np.ndarray]) -> None:
        rng = np.random.default_rng(self.seed)
        self.x_scaler_ = MinMaxScaler().fit(np.concatenate(us))
        self.y_scaler_ = MinMaxScaler().fit(np.concatenate(ys))
        us_s = [self.x_scaler_.transform(u) for u in us]
        ys_s = [self.y_scaler_.transform(y) for y in ys]
        # Closed-loop feedback starts from the training targets' mean (the best constant guess), scaled.
        self.y_init_ = float(np.mean(np.concatenate(ys_s)))
        rows = [self._open_loop_rows(u, y, self.lag_steps_) for u, y in zip(us_s, ys_s, strict=True)]
        x = torch.as_tensor(np.concatenate([r[0] for r in rows]), dtype=_DTYPE)
        t = torch.as_tensor(np.concatenate([r[1] for r in rows]), dtype=_DTYPE)
        val = torch.as_tensor(
            split_validation(
                [len(r[1]) for r in rows], float(self.validation_fraction), self._split_mode(), rng
            )
        )
        params = init_mlp(x.shape[1], tuple(self.hidden_sizes), self.activation, self.init, rng)
        result = self._train_open_loop(params, x[~val], t[~val], x[val], t[val], rng)
        self.training_results_ = {"open_loop": result}
        params = result.params
        if self._training_mode() == "closed_loop":
            result = self._train_closed_loop(params, us_s, ys_s, rng)
            self.training_results_["closed_loop"] = result
            params = result.params
        self.network_ = {k: v.detach().clone() for k, v in params.items()}

    def _train_open_loop(
        self,
        params: dict[str, torch.Tensor],
        x: torch.Tensor,
        t: torch.Tensor,
        x_val: torch.Tensor,
        t_val: torch.Tensor,
        rng: np.random.Generator,
    ) -> LMResult | AdamResult:
        act = self.activation
        val_fn = None
        if len(t_val):

            def val_fn(p: dict[str, torch.Tensor]) -> float:
                return float(torch.mean((mlp_forward(p, x_val, act) - t_val) ** 2))

        if self.trainer == "lm":

            def jacobian_fn(p: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
                out, jac, _ = mlp_jacobian(p, x, act)
                return out - t, jac

            return levenberg_marquardt(
                lambda p: mlp_forward(p, x, act) - t,
                params,
                jacobian_fn=jacobian_fn,
                val_fn=val_fn,
                epochs=self.epochs,
                max_fail=self.patience,
                progress=self.progress,
            )

        def loss_fn(p: dict[str, torch.Tensor], idx: np.ndarray) -> torch.Tensor:
            i = torch.as_tensor(idx)
            return torch.mean((mlp_forward(p, x[i], act) - t[i]) ** 2)

        return adam(
            loss_fn,
            params,
            len(t),
            val_fn=val_fn,
            epochs=self.epochs,
            # In closed-loop training batch_size counts records; the open-loop warm start keeps 256 rows.
            batch_size=(self.batch_size if self._training_mode() == "open_loop" else None) or 256,
            learning_rate=float(self.learning_rate),
            patience=self.patience,
            seed=int(rng.integers(2**31)),
            progress=self.progress,
        )

    def _train_closed_loop(
        self,
        params: dict[str, torch.Tensor],
        us_s: list[np.ndarray],
        ys_s: list[np.ndarray],
        rng: np.random.Generator,
    ) -> LMResult | AdamResult:  # pragma: no cover - only NARX trains in closed loop
        raise NotImplementedError

    # ---- prediction helpers --------------------------------------------------------------------------------
    def _static_outputs(self, us: list[np.ndarray], ys: list[np.ndarray] | None) -> list[np.ndarray]:
        """Network outputs with true (or no) feedback, on the step axis (NaN where taps are missing)."""
        outs = []
        for i, u in enumerate(us):
            y_s = self.y_scaler_.transform(ys[i]) if ys is not None else None
            x, _, steps = self._open_loop_rows(self.x_scaler_.transform(u), y_s, self.lag_steps_)
            with torch.no_grad():
                s = mlp_forward(self.network_, torch.as_tensor(x, dtype=_DTYPE), self.activation).numpy()
            out = np.full(len(u), np.nan)
            out[steps] = self.y_scaler_.inverse_transform(s)
            outs.append(out)
        return outs

    # ---- persistence ---------------------------------------------------------------------------------------
    def _get_state(self) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
        tensors = {f"network.{k}": v for k, v in self.network_.items()}
        for prefix, scaler in (("x_scaler", self.x_scaler_), ("y_scaler", self.y_scaler_)):
            for k, v in scaler.get_state().items():
                tensors[f"{prefix}.{k}"] = torch.as_tensor(v, dtype=_DTYPE)
        return {"y_init": self.y_init_, "network_keys": list(self.network_)}, tensors

    def _set_state(self, meta: dict[str, Any], tensors: dict[str, torch.Tensor], n_inputs: int) -> None:
        n_layers = len(tuple(self.hidden_sizes)) + 1
        names = _layer_names(n_layers)
        if list(meta["network_keys"]) != names:
            raise ValueError(
                f"network layers {meta['network_keys']} do not match hidden_sizes {self.hidden_sizes}"
            )
        network = {k: tensors[f"network.{k}"].to(_DTYPE) for k in names}
        n_reg = len(self._input_delays()) * n_inputs + len(self._feedback_delays())
        sizes = (n_reg, *self.hidden_sizes, 1)
        for i in range(n_layers):
            if tuple(network[f"layers.{i}.weight"].shape) != (sizes[i + 1], sizes[i]):
                raise ValueError(f"layer {i} weight has shape {tuple(network[f'layers.{i}.weight'].shape)}")
        self.network_ = network
        self.x_scaler_, self.y_scaler_ = (
            MinMaxScaler.from_state(
                {k: tensors[f"{p}.{k}"].numpy() for k in ("data_min", "data_max", "scale", "offset")}
            )
            for p in ("x_scaler", "y_scaler")
        )
        if self.x_scaler_.scale_.shape != (n_inputs,):
            raise ValueError(f"input scaler has {self.x_scaler_.scale_.shape} entries for {n_inputs} inputs")
        self.y_init_ = float(meta["y_init"])


# ------------------------------------------------------------------------------------------------------------
# Closed loop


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
        self.xu = torch.as_tensor(xu, dtype=_DTYPE)
        self.target = torch.as_tensor(target, dtype=_DTYPE)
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
    n_layers = len(params) // 2
    m = state.shape[1]
    n_u = xu.shape[2]
    w0 = params["layers.0.weight"]
    zu = torch.matmul(xu, w0[:, :n_u].T) + params["layers.0.bias"]  # input part of the first layer, all steps
    w_fb = w0[:, n_u:].T
    cols = torch.as_tensor([m - d for d in feedback_delays])
    last = n_layers - 1
    w_out, b_out = params[f"layers.{last}.weight"][0], params[f"layers.{last}.bias"]
    outs = []
    for k in range(xu.shape[1]):
        z = torch.addmm(zu[:, k], state[:, cols], w_fb)
        if n_layers == 1:
            o = z[:, 0]
        else:
            a = _act(activation, z)
            for i in range(1, last):
                a = _act(
                    activation, torch.addmm(params[f"layers.{i}.bias"], a, params[f"layers.{i}.weight"].T)
                )
            o = torch.addmv(b_out, a, w_out)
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
    weights = [
        (params[f"layers.{i}.weight"].numpy(), params[f"layers.{i}.bias"].numpy())
        for i in range(len(params) // 2)
    ]
    act = scipy.special.expit if activation == "logsig" else np.tanh
    b, k_steps, n_u = xu.shape
    m = state.shape[1]
    w0, b0 = weights[0]
    zu = xu @ w0[:, :n_u].T + b0
    w_fb = w0[:, n_u:].T
    cols = np.asarray([m - d for d in feedback_delays])
    buf = np.empty((b, m + k_steps))
    buf[:, :m] = state
    w_out, b_out = weights[-1][0][0], weights[-1][1][0]
    hidden = weights[1:-1]
    linear = len(weights) == 1
    with np.errstate(over="ignore", invalid="ignore"):  # an unstable linear network may overflow: inf/NaN out
        for k in range(k_steps):
            z = zu[:, k] + buf[:, k + cols] @ w_fb
            if linear:
                buf[:, m + k] = z[:, 0]
                continue
            a = act(z)
            for w, bias in hidden:
                a = act(a @ w.T + bias)
            buf[:, m + k] = a @ w_out + b_out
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
        self.state0 = torch.full((data.xu.shape[0], self.m), y_init, dtype=_DTYPE)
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


class NARXEstimator(_NeuralEstimator):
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
    x_scaler_, y_scaler_ : MinMaxScaler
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
        return _choice("training", self.training, TRAININGS)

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
        delays = self._feedback_delays()
        data = _ClosedLoopData(us_s, ys_s, self._input_delays(), self.lag_steps_)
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
            state = torch.full((len(idx), m), y_init, dtype=_DTYPE)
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
        data = _ClosedLoopData([self.x_scaler_.transform(u) for u in us], None, self._input_delays(), 0)
        state = np.full((len(us), max(self._feedback_delays())), self.y_init_)
        outs = _rollout_numpy(self.network_, data.xu.numpy(), state, self._feedback_delays(), self.activation)
        outs = self.y_scaler_.inverse_transform(outs)
        result = []
        for r, u in enumerate(us):
            s = np.full(len(u), np.nan)
            s[data.k0 :] = outs[r, : data.lengths[r]]
            result.append(s)
        return result

    def _one_step(self, us: list[np.ndarray], ys: list[np.ndarray]) -> list[np.ndarray]:
        return self._static_outputs(us, ys)
