"""Levenberg–Marquardt least squares, after MATLAB's ``trainlm``.

Each epoch solves ``(JᵀJ + mu·I) dθ = −Jᵀr`` (Cholesky, LAPACK) for the residuals ``r(θ)`` and their Jacobian ``J``. A
step that lowers the training performance (mean squared residual, MATLAB's ``mse``) is taken and ``mu`` is
multiplied by ``mu_dec``; otherwise ``mu`` is multiplied by ``mu_inc`` and the step recomputed, until ``mu``
exceeds ``mu_max``. Training stops, in ``trainlm``'s order of checks, when the performance reaches ``goal``,
after ``epochs`` epochs, after ``max_time`` seconds, when the gradient norm falls below ``min_grad``, when
``mu`` exceeds ``mu_max``, or when the validation performance has failed to improve ``max_fail`` epochs in a
row; with a validation function the parameters with the best validation performance are returned (as
``trainlm`` does).

Defaults are ``trainlm``'s: ``mu=1e-3, mu_dec=0.1, mu_inc=10, mu_max=1e10, min_grad=1e-7, max_fail=6,
epochs=1000, goal=0``. The Jacobian comes from ``torch.func.jacfwd`` unless the caller supplies a faster one
(forward mode, since the parameters are far fewer than the residuals).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import torch
from torch.func import jacfwd
from tqdm.auto import tqdm

__all__ = ["LMResult", "ParamLayout", "levenberg_marquardt"]

Params = torch.Tensor | Mapping[str, torch.Tensor]


class ParamLayout:
    """Flatten a dict of tensors into one float64 vector and back (dict order = vector order).

    A bare 1-D tensor is its own layout.
    """

    def __init__(self, params: Params) -> None:
        self.is_dict = isinstance(params, Mapping)
        items = list(params.items()) if self.is_dict else [("", params)]
        self.names = [n for n, _ in items]
        self.shapes = [tuple(t.shape) for _, t in items]
        self.numels = [math.prod(s) for s in self.shapes]
        self.size = sum(self.numels)

    def flatten(self, params: Params) -> torch.Tensor:
        if not self.is_dict:
            return params.detach().reshape(-1).to(torch.float64).clone()
        return torch.cat([params[n].detach().reshape(-1).to(torch.float64) for n in self.names])

    def unflatten(self, theta: torch.Tensor) -> Params:
        if not self.is_dict:
            return theta.view(self.shapes[0])
        parts = torch.split(theta, self.numels)
        return {n: p.view(s) for n, p, s in zip(self.names, parts, self.shapes, strict=True)}


def _normal_equations(r: torch.Tensor, j: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """``JᵀJ`` (upper triangle, BLAS ``syrk``: half the work of a general product, 2.5× faster here) and ``Jᵀr``."""
    jn = j.to(torch.float64).contiguous().numpy()
    jtj = scipy.linalg.blas.dsyrk(1.0, jn.T, trans=0)  # jn.T is Fortran-ordered: no copy
    return jtj, jn.T @ r.to(torch.float64).numpy()


@dataclass(frozen=True)
class LMResult:
    """Outcome of :func:`levenberg_marquardt`.

    Attributes
    ----------
    params
        Returned parameters (best validation performance if a validation function was given, else the last),
        in the structure of ``params0``, float64.
    perf
        Training performance (mean squared residual) at the start of each epoch and after the last one.
    val_perf
        Validation performance at the same points, or ``None``.
    mu
        ``mu`` at the same points.
    gradient
        Norm of the gradient of the sum of squared residuals, ``‖2 Jᵀr‖``, at the same points.
    stop_reason
        One of ``"goal"``, ``"max_epochs"``, ``"max_time"``, ``"min_grad"``, ``"max_mu"``, ``"validation"``.
    epochs
        Number of epochs run (Levenberg–Marquardt iterations).
    best_epoch
        Index into the histories of the returned parameters.
    """

    params: Params
    perf: np.ndarray
    val_perf: np.ndarray | None
    mu: np.ndarray
    gradient: np.ndarray
    stop_reason: str
    epochs: int
    best_epoch: int


def levenberg_marquardt(
    residual_fn: Callable[[Params], torch.Tensor],
    params0: Params,
    *,
    jacobian_fn: Callable[[Params], tuple[torch.Tensor, torch.Tensor]] | None = None,
    val_fn: Callable[[Params], float] | None = None,
    epochs: int = 1000,
    goal: float = 0.0,
    mu: float = 1e-3,
    mu_dec: float = 0.1,
    mu_inc: float = 10.0,
    mu_max: float = 1e10,
    min_grad: float = 1e-7,
    max_fail: int = 6,
    max_time: float = math.inf,
    progress: bool = False,
) -> LMResult:
    """Minimise ``mean(residual_fn(θ)²)`` by Levenberg–Marquardt (MATLAB ``trainlm``; see the module
    docstring).

    Parameters
    ----------
    residual_fn
        ``θ → r``, residuals of shape ``(N,)``; ``θ`` has the structure of ``params0`` (float64).
    params0
        Initial parameters: a 1-D tensor or a dict of tensors.
    jacobian_fn
        Optional ``θ → (r, J)`` with ``J`` of shape ``(N, P)``, columns in the flattened order of ``params0``
        (dict order, each tensor row-major). Default: ``torch.func.jacfwd`` of ``residual_fn``.
    val_fn
        Optional ``θ → validation performance`` (lower is better) for early stopping.
    epochs, goal, mu, mu_dec, mu_inc, mu_max, min_grad, max_fail, max_time
        As ``trainlm``'s ``trainParam`` (``max_time`` is ``time`` [s]).
    progress
        Show a tqdm progress bar.

    Returns
    -------
    LMResult
    """
    _check_settings(epochs, max_fail, mu, mu_dec, mu_inc)
    layout = ParamLayout(params0)
    theta = layout.flatten(params0)

    def residuals(th: torch.Tensor) -> torch.Tensor:
        return residual_fn(layout.unflatten(th))

    jacobian = _jacobian(layout, residuals, jacobian_fn)

    def validation(th: torch.Tensor) -> float | None:
        if val_fn is None:
            return None
        v = float(val_fn(layout.unflatten(th)))
        return v if math.isfinite(v) else math.inf

    start = time.perf_counter()
    r, j = jacobian(theta)
    _check_initial(r, j, layout.size)
    n = r.shape[0]
    perf = float(r @ r) / n
    jtj, jtr, grad = _linearise(r, j)
    run = _Run(theta, perf, validation(theta), mu, grad)
    bar = tqdm(total=epochs, disable=not progress, desc="LM", leave=False)
    epoch = 0
    try:
        while not (
            stop := _stop_reason(
                perf <= goal,
                epoch >= epochs,
                time.perf_counter() - start >= max_time,
                grad < min_grad,
                mu > mu_max,
                val_fn is not None and run.fails >= max_fail,
            )
        ):
            theta, perf, mu, accepted = _damped_step(
                jtj, jtr, theta, perf, mu, lambda th: residuals(th).detach(), n, mu_dec, mu_inc, mu_max
            )
            epoch += 1
            if accepted:
                jtj, jtr, grad = _linearise(*jacobian(theta))
            val = validation(theta)
            run.record(epoch, theta, perf, val, mu, grad)
            bar.update(1)
            if progress:
                bar.set_postfix(
                    perf=f"{perf:.3e}", val=f"{val:.3e}" if val is not None else "-", mu=f"{mu:.0e}"
                )
    finally:
        bar.close()
    return run.result(layout, stop, epoch)


def _check_settings(epochs: int, max_fail: int, mu: float, mu_dec: float, mu_inc: float) -> None:
    """``ValueError`` naming every setting and its valid range unless all are valid."""
    if epochs < 0 or max_fail < 1 or not (0.0 < mu_dec < 1.0 < mu_inc) or mu <= 0.0:
        raise ValueError(
            f"invalid LM settings: epochs={epochs} (>= 0), max_fail={max_fail} (>= 1), "
            f"mu={mu} (> 0), mu_dec={mu_dec} (in (0, 1)), mu_inc={mu_inc} (> 1)"
        )


def _check_initial(r: torch.Tensor, j: torch.Tensor, n_params: int) -> None:
    """``ValueError`` unless the residuals are (N,), the Jacobian (N, n_params), and both finite."""
    if r.ndim != 1 or j.shape != (r.shape[0], n_params):
        raise ValueError(f"residuals must be (N,) and the Jacobian (N, {n_params}); got {r.shape}, {j.shape}")
    if not (torch.isfinite(r).all() and torch.isfinite(j).all()):
        raise ValueError("residuals or Jacobian are not finite at the initial parameters")


def _linearise(r: torch.Tensor, j: torch.Tensor) -> tuple[np.ndarray, np.ndarray, float]:
    """``JᵀJ`` (upper triangle), ``Jᵀr`` and the gradient norm ``‖2 Jᵀr‖`` at the current point."""
    jtj, jtr = _normal_equations(r, j)
    return jtj, jtr, 2.0 * float(np.linalg.norm(jtr))


class _Run:
    """The histories of one run (:class:`LMResult`'s ``perf``, ``val_perf``, ``mu``, ``gradient``) and the
    parameters it returns: with validation, the best so far and the epochs since it improved (``fails``, ties
    count as failures as in ``trainlm``); without, the last."""

    def __init__(self, theta: torch.Tensor, perf: float, val: float | None, mu: float, grad: float) -> None:
        self.best_theta, self.best_val, self.best_epoch, self.fails = theta, val, 0, 0
        self.perf, self.val, self.mu, self.grad = [perf], [val], [mu], [grad]

    def record(
        self, epoch: int, theta: torch.Tensor, perf: float, val: float | None, mu: float, grad: float
    ) -> None:
        """Append the state after ``epoch`` and update the returned parameters."""
        if val is None:
            self.best_theta, self.best_epoch = theta, epoch
        elif val < self.best_val:
            self.best_val, self.best_theta, self.best_epoch, self.fails = val, theta, epoch, 0
        else:
            self.fails += 1
        self.perf.append(perf)
        self.val.append(val)
        self.mu.append(mu)
        self.grad.append(grad)

    def result(self, layout: ParamLayout, stop: str, epochs: int) -> LMResult:
        return LMResult(
            params=layout.unflatten(self.best_theta.clone()),
            perf=np.asarray(self.perf),
            val_perf=None if self.val[0] is None else np.asarray(self.val, dtype=np.float64),
            mu=np.asarray(self.mu),
            gradient=np.asarray(self.grad),
            stop_reason=stop,
            epochs=epochs,
            best_epoch=self.best_epoch,
        )


_STOP_REASONS = ("goal", "max_epochs", "max_time", "min_grad", "max_mu", "validation")


def _stop_reason(*conditions: bool) -> str:
    """The first of :data:`_STOP_REASONS` (``trainlm``'s order of checks) whose condition holds, else ``""``."""
    return next((name for name, hit in zip(_STOP_REASONS, conditions, strict=True) if hit), "")


def _jacobian(
    layout: ParamLayout,
    residuals: Callable[[torch.Tensor], torch.Tensor],
    jacobian_fn: Callable[[Params], tuple[torch.Tensor, torch.Tensor]] | None,
) -> Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]]:
    """``θ → (r, J)`` on the flat parameter vector: the caller's ``jacobian_fn`` or ``torch.func.jacfwd``."""
    if jacobian_fn is not None:

        def given(th: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            r, j = jacobian_fn(layout.unflatten(th))
            return r.detach(), j.detach()

        return given

    def with_aux(th: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        res = residuals(th)
        return res, res

    jac = jacfwd(with_aux, has_aux=True)

    def forward(th: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        j, r = jac(th)
        return r.detach(), j.detach()

    return forward


def _damped_step(
    jtj: np.ndarray,
    jtr: np.ndarray,
    theta: torch.Tensor,
    perf: float,
    mu: float,
    residuals: Callable[[torch.Tensor], torch.Tensor],
    n: int,
    mu_dec: float,
    mu_inc: float,
    mu_max: float,
) -> tuple[torch.Tensor, float, float, bool]:
    """One epoch's search: solve ``(JᵀJ + mu·I) dθ = Jᵀr`` and raise ``mu`` until the step lowers the
    performance (then lower ``mu``) or ``mu`` passes ``mu_max``. Returns ``(θ, perf, mu, accepted)``."""
    while mu <= mu_max:
        a = jtj.copy()
        a[np.diag_indices_from(a)] += mu
        try:
            chol = scipy.linalg.cho_factor(a, lower=False, overwrite_a=True, check_finite=False)
        except (np.linalg.LinAlgError, ValueError):
            chol = None  # not positive definite in floating point: treat as a failed step
        if chol is not None:
            step = scipy.linalg.cho_solve(chol, jtr, check_finite=False)
            trial = theta - torch.from_numpy(step)
            r_trial = residuals(trial)
            perf_trial = float(r_trial @ r_trial) / n
            if math.isfinite(perf_trial) and perf_trial < perf:
                return trial, perf_trial, max(mu * mu_dec, 1e-20), True
        mu *= mu_inc  # singular system or no decrease: a more gradient-descent-like step
    return theta, perf, mu, False
