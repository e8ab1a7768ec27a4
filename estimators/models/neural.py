"""Initialisation, open-loop training and persistence shared by the neural tapped-delay estimators,
:class:`~estimators.models.narx.NARXEstimator` and :class:`~estimators.models.bp.BPEstimator`.

Inputs and target are scaled to [−1, 1] per channel as MATLAB's ``mapminmax`` (a scikit-learn
``MinMaxScaler`` fitted on the data given to ``fit``, :mod:`estimators.models.scaling`); training residuals are in these scaled units (``trainlm``
with ``normalization='standard'``), which makes ``min_grad`` and ``goal`` independent of the road's amplitude.
Computations run in float64.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from estimators.training import AdamResult, LMResult, adam, levenberg_marquardt

from .mlp import ACTIVATIONS, DTYPE, init_mlp, layer_names, mlp_forward, mlp_jacobian
from .records import split_validation
from .scaling import SCALER_STATE, fit_scaler, scale, scaler_from_state, scaler_state, unscale
from .tapped_delay import TappedDelayEstimator

__all__ = ["NeuralTappedDelayEstimator"]

TRAINERS = ("lm", "adam")
INITS = ("nguyen_widrow", "uniform01")
SPLITS = ("auto", "random", "tail")


class NeuralTappedDelayEstimator(TappedDelayEstimator):
    """Scaling, initialisation, open-loop training and persistence shared by NARX and BP (module docstring).

    Fitted attributes: ``network_`` (weight dict, :mod:`estimators.models.mlp`), ``x_scaler_`` /
    ``y_scaler_`` (scikit-learn ``MinMaxScaler`` to [−1, 1]), ``y_init_`` (scaled value the closed-loop
    feedback starts from) and ``training_results_``.
    """

    def _training_mode(self) -> str:
        return "open_loop"

    def _validate_params(self) -> None:
        self._validate_base_params()
        self._choice("activation", self.activation, ACTIVATIONS)
        self._choice("trainer", self.trainer, TRAINERS)
        self._choice("init", self.init, INITS)
        self._choice("validation_split", self.validation_split, SPLITS)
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
        self.x_scaler_ = fit_scaler(np.concatenate(us))
        self.y_scaler_ = fit_scaler(np.concatenate(ys))
        us_s = [scale(self.x_scaler_, u) for u in us]
        ys_s = [scale(self.y_scaler_, y) for y in ys]
        # Closed-loop feedback starts from the training targets' mean (the best constant guess), scaled.
        self.y_init_ = float(np.mean(np.concatenate(ys_s)))
        rows = [self._open_loop_rows(u, y, self.lag_steps_) for u, y in zip(us_s, ys_s, strict=True)]
        x = torch.as_tensor(np.concatenate([r[0] for r in rows]), dtype=DTYPE)
        t = torch.as_tensor(np.concatenate([r[1] for r in rows]), dtype=DTYPE)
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
            y_s = scale(self.y_scaler_, ys[i]) if ys is not None else None
            x, _, steps = self._open_loop_rows(scale(self.x_scaler_, u), y_s, self.lag_steps_)
            with torch.no_grad():
                s = mlp_forward(self.network_, torch.as_tensor(x, dtype=DTYPE), self.activation).numpy()
            out = np.full(len(u), np.nan)
            out[steps] = unscale(self.y_scaler_, s)
            outs.append(out)
        return outs

    # ---- streaming -----------------------------------------------------------------------------------------
    def stepper(self, n_envs: int = 1) -> Any:
        """The closed loop, step by step, for ``n_envs`` environments
        (:class:`~estimators.streaming.recursive.MLPStepper`)."""
        from estimators.streaming.recursive import MLPStepper

        self._check_is_fitted()
        return MLPStepper(self, n_envs)

    # ---- persistence ---------------------------------------------------------------------------------------
    def _get_fitted(self) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
        tensors = {f"network.{k}": v for k, v in self.network_.items()}
        for prefix, scaler in (("x_scaler", self.x_scaler_), ("y_scaler", self.y_scaler_)):
            for k, v in scaler_state(scaler).items():
                tensors[f"{prefix}.{k}"] = torch.as_tensor(v, dtype=DTYPE)
        return {"y_init": self.y_init_, "network_keys": list(self.network_)}, tensors

    def _set_fitted(self, meta: dict[str, Any], tensors: dict[str, torch.Tensor], n_inputs: int) -> None:
        n_layers = len(tuple(self.hidden_sizes)) + 1
        names = layer_names(n_layers)
        if list(meta["network_keys"]) != names:
            raise ValueError(
                f"network layers {meta['network_keys']} do not match hidden_sizes {self.hidden_sizes}"
            )
        network = {k: tensors[f"network.{k}"].to(DTYPE) for k in names}
        n_reg = len(self.input_delays_) * n_inputs + len(self.feedback_delays_)
        sizes = (n_reg, *self.hidden_sizes, 1)
        for i in range(n_layers):
            if tuple(network[f"layers.{i}.weight"].shape) != (sizes[i + 1], sizes[i]):
                raise ValueError(f"layer {i} weight has shape {tuple(network[f'layers.{i}.weight'].shape)}")
        self.network_ = network
        self.x_scaler_, self.y_scaler_ = (
            scaler_from_state({k: tensors[f"{p}.{k}"].numpy() for k in SCALER_STATE})
            for p in ("x_scaler", "y_scaler")
        )
        if self.x_scaler_.scale_.shape != (n_inputs,) or self.y_scaler_.scale_.shape != (1,):
            raise ValueError(
                f"scalers have {self.x_scaler_.scale_.shape} / {self.y_scaler_.scale_.shape} entries for "
                f"{n_inputs} inputs and one target"
            )
        self.y_init_ = float(meta["y_init"])
