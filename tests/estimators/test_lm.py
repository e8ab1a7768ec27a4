"""Levenberg–Marquardt (MATLAB trainlm) and Adam trainers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from estimators.training import AdamResult, LMResult, ParamLayout, adam, levenberg_marquardt

# torch.func's first use compiles decompositions through torch.jit.script, which torch 2.13 deprecates.
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.script` is deprecated:DeprecationWarning")


def _linear_problem(seed: int = 0, n: int = 60, p: int = 6) -> tuple[torch.Tensor, torch.Tensor]:
    rng = np.random.default_rng(seed)
    return torch.as_tensor(rng.standard_normal((n, p))), torch.as_tensor(rng.standard_normal(n))


def test_lm_reaches_the_linear_least_squares_solution():
    a, b = _linear_problem()
    result = levenberg_marquardt(lambda th: a @ th - b, torch.zeros(a.shape[1], dtype=torch.float64))
    expected = np.linalg.lstsq(a.numpy(), b.numpy(), rcond=None)[0]
    assert isinstance(result, LMResult)
    np.testing.assert_allclose(result.params.numpy(), expected, rtol=0, atol=1e-8)
    assert result.stop_reason in {"min_grad", "max_mu"}
    assert np.all(np.diff(result.perf) <= 0.0)  # LM only accepts steps that lower the training error


def test_lm_dict_params_and_custom_jacobian_match_default():
    a, b = _linear_problem(1)
    params0 = {"w": torch.zeros(4, dtype=torch.float64), "c": torch.zeros(2, dtype=torch.float64)}

    def residual(p):
        return a[:, :4] @ p["w"] + a[:, 4:] @ p["c"] - b

    default = levenberg_marquardt(residual, params0)
    custom = levenberg_marquardt(residual, params0, jacobian_fn=lambda p: (residual(p), a))
    expected = np.linalg.lstsq(a.numpy(), b.numpy(), rcond=None)[0]
    for result in (default, custom):
        got = np.concatenate([result.params["w"].numpy(), result.params["c"].numpy()])
        np.testing.assert_allclose(got, expected, atol=1e-8)


def test_lm_returns_best_validation_weights():
    # With a large initial mu the steps start small and grow as mu shrinks, so the iterates move from 0 to the
    # training optimum (1, 1) passing the validation optimum (0.5, 0.5): validation error falls, then rises.
    target, val_target = torch.ones(2, dtype=torch.float64), torch.full((2,), 0.5, dtype=torch.float64)
    seen: list[tuple[np.ndarray, float]] = []

    def val_fn(th):
        value = float(torch.sum((th - val_target) ** 2))
        seen.append((th.numpy().copy(), value))
        return value

    result = levenberg_marquardt(
        lambda th: th - target,
        torch.zeros(2, dtype=torch.float64),
        val_fn=val_fn,
        mu=1e3,
        min_grad=0,
        goal=-1,
    )
    assert result.stop_reason == "validation"
    best_params, best_value = min(seen, key=lambda s: s[1])
    np.testing.assert_array_equal(result.params.numpy(), best_params)
    assert result.val_perf[result.best_epoch] == best_value
    assert result.val_perf[-1] > best_value  # training went on past the best point...
    assert result.epochs - result.best_epoch == 6  # ...for exactly max_fail epochs
    assert not np.allclose(result.params.numpy(), target.numpy())


def test_lm_mu_schedule_and_epoch_limit():
    a, b = _linear_problem(2)
    x = torch.zeros(a.shape[1], dtype=torch.float64)

    def residual(th):  # mildly nonlinear, so LM needs several epochs
        return torch.tanh(a @ th) - 0.5 * torch.tanh(b)

    result = levenberg_marquardt(residual, x, epochs=3, progress=True)
    assert result.stop_reason == "max_epochs"
    assert result.epochs == 3 and len(result.perf) == len(result.mu) == len(result.gradient) == 4
    assert result.mu[0] == 1e-3
    assert result.mu[1] == pytest.approx(1e-4)  # a successful first step divides mu by 10
    assert result.val_perf is None


def test_lm_goal_and_invalid_settings():
    a, b = _linear_problem(3)
    x0 = torch.zeros(a.shape[1], dtype=torch.float64)
    result = levenberg_marquardt(lambda th: a @ th - b, x0, goal=10.0)
    assert result.stop_reason == "goal" and result.epochs == 0
    with pytest.raises(ValueError, match="mu_dec"):
        levenberg_marquardt(lambda th: th, torch.zeros(2, dtype=torch.float64), mu_dec=2.0)
    with pytest.raises(ValueError, match="not finite"):
        levenberg_marquardt(lambda th: th * float("nan"), torch.zeros(2, dtype=torch.float64))


def test_param_layout_round_trip():
    params = {"a": torch.arange(6.0).reshape(2, 3), "b": torch.tensor([7.0])}
    layout = ParamLayout(params)
    flat = layout.flatten(params)
    assert flat.dtype == torch.float64 and layout.size == 7
    back = layout.unflatten(flat)
    assert back["a"].shape == (2, 3)
    np.testing.assert_array_equal(back["a"].numpy(), params["a"].numpy())


def test_adam_fits_linear_regression_and_keeps_best_validation():
    a, _ = _linear_problem(4, n=400, p=3)
    w_true = torch.tensor([1.0, -2.0, 0.5], dtype=torch.float64)
    y = a @ w_true
    seen: list[tuple[np.ndarray, float]] = []

    def loss_fn(p, idx):
        i = torch.as_tensor(idx)
        return torch.mean((a[i] @ p["w"] - y[i]) ** 2)

    def val_fn(p):
        value = float(torch.mean((a @ p["w"] - y) ** 2))
        seen.append((p["w"].detach().numpy().copy(), value))
        return value

    result = adam(
        loss_fn,
        {"w": torch.zeros(3, dtype=torch.float64)},
        400,
        val_fn=val_fn,
        epochs=300,
        batch_size=32,
        learning_rate=0.05,
        patience=5,
        seed=0,
    )
    assert isinstance(result, AdamResult)
    np.testing.assert_allclose(result.params["w"].numpy(), w_true.numpy(), atol=1e-2)
    best_params, best_value = min(seen, key=lambda s: s[1])
    np.testing.assert_array_equal(result.params["w"].numpy(), best_params)
    assert result.val_perf[result.best_epoch] == best_value


def test_adam_generator_losses_take_one_step_each():
    steps = []

    def loss_fn(p, idx):
        for _ in range(3):  # three chunks, as truncated BPTT yields them
            steps.append(p["w"].detach().clone())
            yield (p["w"] - 1.0).pow(2).sum()

    result = adam(loss_fn, {"w": torch.zeros(1, dtype=torch.float64)}, 1, epochs=2, learning_rate=0.1)
    assert len(steps) == 6 and result.epochs == 2 and result.stop_reason == "max_epochs"
    assert all(float(s1) > float(s0) for s0, s1 in itertools.pairwise(steps))  # updated in between


def test_adam_seed_makes_it_reproducible():
    a, b = _linear_problem(5, n=100, p=2)

    def loss_fn(p, idx):
        i = torch.as_tensor(idx)
        return torch.mean((a[i] @ p["w"] - b[i]) ** 2)

    runs = [
        adam(loss_fn, {"w": torch.zeros(2, dtype=torch.float64)}, 100, epochs=5, batch_size=10, seed=s)
        for s in (1, 1, 2)
    ]
    np.testing.assert_array_equal(runs[0].params["w"].numpy(), runs[1].params["w"].numpy())
    assert not np.array_equal(runs[0].params["w"].numpy(), runs[2].params["w"].numpy())
