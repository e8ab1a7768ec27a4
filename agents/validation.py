"""Keep the best policy seen during training, judged on validation roads (model selection, early-stopping style).

SAC on the active task does not improve monotonically: residual agents of one configuration ended 40 000 steps
anywhere between 14 % better and 27 % worse than the LQG they started from (seeds 0–4, same hyperparameters). This
callback scores the deterministic policy every ``every`` steps (and before the first update) on fixed validation
seeds — disjoint from the training stream and from the held-out evaluation seeds — by its mean episode return
(the training reward, constraint penalties included), and at the end of training puts the best weights back into
the model. SB3's ``EvalCallback`` saves the best model too, but it draws its validation episodes from a running
random stream (different roads at every evaluation) and writes a file per improvement; here every evaluation
sees the same roads and the best weights stay in memory.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["VALIDATION_SEEDS", "best_on_validation", "episode_return"]

#: Validation seeds of the active task (training streams start at seeds 0–4, held-out evaluation at 1000).
VALIDATION_SEEDS: tuple[int, ...] = (500, 501, 502, 503)


def episode_return(model: Any, env: Any, seed: int) -> float:
    """The return of one deterministic episode of ``model`` on ``env`` from ``seed``."""
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        action = model.predict(obs, deterministic=True)[0]
        obs, r, term, trunc, _ = env.step(action)
        total += float(r)
        done = term or trunc
    return total


def best_on_validation(make_env: Callable[[], Any], every: int, seeds: Sequence[int] = VALIDATION_SEEDS):
    """The callback (an SB3 ``BaseCallback``; built here so SB3 is imported only when training)."""
    from stable_baselines3.common.callbacks import BaseCallback

    if every < 1:
        raise ValueError(f"every must be a positive number of steps, got {every!r}")
    if not seeds:
        raise ValueError("seeds must name at least one validation seed")

    class BestOnValidation(BaseCallback):
        """Module docstring. ``history``: (step, mean return) of every evaluation; ``best_step``."""

        def __init__(self) -> None:
            super().__init__()
            self.env = make_env()
            self.env_seeds = tuple(int(s) for s in seeds)
            self.history: list[tuple[int, float]] = []
            self.best_step = -1
            self._best: dict[str, Any] | None = None
            self._best_score = -np.inf

        def _evaluate(self) -> None:
            n = int(self.model.num_timesteps)
            score = float(np.mean([episode_return(self.model, self.env, s) for s in seeds]))
            self.history.append((n, round(score, 6)))
            if score > self._best_score:
                self._best_score, self.best_step = score, n
                self._best = copy.deepcopy(self.model.policy.state_dict())

        def _on_training_start(self) -> None:
            self._last = int(self.model.num_timesteps)
            self._evaluate()

        def _on_step(self) -> bool:
            if self.model.num_timesteps - self._last >= every:
                self._last = int(self.model.num_timesteps)
                self._evaluate()
            return True

        def _on_training_end(self) -> None:
            self._evaluate()
            if self._best is not None:
                self.model.policy.load_state_dict(self._best)

    return BestOnValidation()
