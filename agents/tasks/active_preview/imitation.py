"""Start a residual agent from the preview LQ: behaviour cloning of a privileged teacher, before RL fine-tuning.

The preview LQ fed the estimate (:mod:`agents.tasks.active_preview.lq_preview`) reads the true state and the road under the
wheels now; the agent reads only the sensors, the estimated preview buffer and the Wk filter state. Cloning the
teacher gives the agent a deployable approximation of it to start from (teacher–student distillation); SAC then
fine-tunes on the constrained reward, and :mod:`agents.validation` keeps the best policy (the clone included).

:func:`teacher_rollouts` drives the agent env with the residual that makes the total force the teacher's,
``a* = clip((f_LQ − f_LQG)/1000 N, −1, 1)``, and records the agent's observations and ``a*``;
:func:`clone_into_sac` fits the SAC actor's deterministic action ``tanh(μ(obs))`` to ``a*`` by mean squared error
(Adam, mini-batches; torch), leaving the log-std head as it was.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from .agent_env import ActiveResidual, make_agent_env
from .env import MAX_FORCE_N
from .lq_preview import PreviewLQController
from .reward import AGENT_LQ_ROW
from .specs import EST, TRUE, spec_key
from .tuning import load_weights

__all__ = ["clone_into_sac", "teacher_rollouts"]


def _find(env: Any, cls: type) -> Any:
    e = env
    while not isinstance(e, cls):
        if not hasattr(e, "env"):
            raise ValueError(f"no {cls.__name__} in the wrapper stack of {env}")
        e = e.env
    return e


def teacher_rollouts(
    road: str, seeds: Sequence[int], env_kwargs: dict[str, Any] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Observations (N, n_obs) and teacher residual actions (N, 4) of one episode per seed (module docstring);
    ``road``: ``"estimated"`` or ``"true"`` (the teacher is the LQ with that preview and its tuned weights)."""
    if road not in ("estimated", "true"):
        raise ValueError(f"a preview teacher needs road 'estimated' or 'true', got {road!r}")
    kw = dict(env_kwargs or {})
    kw.pop("lagrangian_step", None)
    env = make_agent_env(road, **kw)
    res = _find(env, ActiveResidual)
    speed = kw.get("speed_kmh", 60.0)
    spec = EST if road == "estimated" else TRUE
    assert spec_key(spec) == AGENT_LQ_ROW[road]
    teacher = PreviewLQController(
        res.env, preview="buffer", weights=load_weights(spec_key(spec), float(speed))
    )
    obs_out, act_out = [], []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        teacher.reset()
        done = False
        while not done:
            o, info = res.last
            f_lq = teacher.act(o, info).astype(float) * res._fmax
            a = np.clip((np.clip(f_lq, -MAX_FORCE_N, MAX_FORCE_N) - res.base_force()) / res.scale_n, -1, 1)
            obs_out.append(obs)
            act_out.append(a.astype(np.float32))
            obs, _, term, trunc, _ = env.step(a)
            done = term or trunc
    return np.asarray(obs_out, np.float32), np.asarray(act_out, np.float32)


def clone_into_sac(
    model: Any, obs: np.ndarray, actions: np.ndarray, epochs: int = 40, batch_size: int = 256, lr: float = 1e-3,
    seed: int = 0,
) -> list[float]:  # fmt: skip
    """Fit the SAC actor's deterministic action to ``actions`` (module docstring); returns the loss per epoch."""
    actor = model.actor
    params = [p for n, p in actor.named_parameters() if not n.startswith("log_std")]
    opt = torch.optim.Adam(params, lr=lr)
    x = torch.as_tensor(obs)
    y = torch.as_tensor(actions)
    gen = torch.Generator().manual_seed(int(seed))
    losses = []
    actor.train()
    for _ in range(int(epochs)):
        perm = torch.randperm(len(x), generator=gen)
        total = 0.0
        for i in range(0, len(x), batch_size):
            idx = perm[i : i + batch_size]
            pred = actor(x[idx], deterministic=True)
            loss = torch.mean((pred - y[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(x))
    actor.eval()
    return losses
