"""The next episodes of a vector environment, prepared a chunk of sub-environments at a time while it steps.

When every sub-environment starts an episode together (the first reset, and every autoreset of equal-length
episodes), their next episodes are already determined: each will be drawn from its own generator, which nothing
else draws from in between. :class:`EpisodePrefetch` draws and synthesises them ahead, :data:`CHUNK`
sub-environments at a time, into a second road buffer; the autoreset then only swaps buffers and computes the
initial states. The episodes are exactly those a reset would draw (:func:`road_env.envs.episodes.sample_batch`
on the same generators in the same states, chunk after chunk in the same order), so vector ≡ single holds bit
for bit whichever way they are prepared (:data:`PREFETCH_MODES`):

``"thread"``
    on one background worker thread (a :class:`concurrent.futures.ThreadPoolExecutor` the environment owns),
    submitted right after the reset. NumPy's FFTs, random fills and array arithmetic release the GIL, so on a
    machine with a free core the synthesis leaves the stepping thread. The worker may run ahead of the
    schedule below, never behind it: a step that finds a due chunk not ready waits for the worker.
``"inline"``
    on the stepping thread, chunk ``c`` of ``n_chunks`` at step ``1 + c (horizon - 1) // n_chunks`` (about
    2 ms of work each for the full car).
``"off"``
    not at all: the autoreset draws the episodes itself (used by the environment, not by this class).

A reset the prefetch did not foresee — with a seed, with options, or of only some sub-environments — cancels
it (waiting for the chunk in progress) and puts the generators it drew from back in their saved states, so the
reset draws exactly what it would have drawn without the prefetch.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TYPE_CHECKING, Any

import numpy as np

from road_env.envs.episodes import CHUNK, sample_batch

if TYPE_CHECKING:
    from road_env.envs.plant import Plant

__all__ = ["PREFETCH_MODES", "EpisodePrefetch", "prefetch_pool"]

#: How a vector environment prepares its next episodes (its ``prefetch=`` keyword).
PREFETCH_MODES: tuple[str, ...] = ("thread", "inline", "off")


def prefetch_pool() -> ThreadPoolExecutor:
    """The one-thread executor a vector environment runs its prefetches on."""
    return ThreadPoolExecutor(max_workers=1, thread_name_prefix="road_env-prefetch")


class EpisodePrefetch:
    """Next episodes of ``len(rngs)`` sub-environments, written into ``Q`` (T+1, n_c, n) and ``O`` (T+1, n,
    n_obs) (``O`` only with sensor noise) while the current episodes run for ``horizon`` steps; on ``pool``'s
    worker thread if given, else on the caller's thread as :meth:`advance` is called."""

    def __init__(
        self,
        plant: Plant,
        rngs: Sequence[np.random.Generator],
        Q: np.ndarray,
        O: np.ndarray | None,
        horizon: int,
        pool: ThreadPoolExecutor | None = None,
    ) -> None:
        self.plant, self.rngs, self.Q, self.O = plant, list(rngs), Q, O
        n = len(self.rngs)
        #: chunks not prepared yet; a chunk leaves the list once it is written
        self.todo = [np.arange(c0, min(c0 + CHUNK, n)) for c0 in range(0, n, CHUNK)]
        span = max(horizon - 1, 1)
        self.due = [1 + (c * span) // len(self.todo) for c in range(len(self.todo))]  # fixed, per chunk
        self.saved: dict[int, object] = {}
        self.speed = np.zeros(n)
        self.gd = np.zeros(n)
        self.road_class = np.empty(n, dtype=object)
        self.const = np.zeros((n, plant.n_obs))
        self.noise_std = np.zeros((n, plant.n_obs))
        self._cancel = threading.Event()
        self._future: Future[None] | None = pool.submit(self._run) if pool is not None else None

    def matches(self, rngs: Sequence[np.random.Generator | None]) -> bool:
        """Whether the sub-environments still hold the generators the prefetch draws from."""
        return len(rngs) == len(self.rngs) and all(a is b for a, b in zip(rngs, self.rngs, strict=True))

    def advance(self, k: int) -> None:
        """Make sure the chunks due by step ``k`` of the current episodes are prepared."""
        left = len(self.todo)  # one read: the worker only ever shortens the list
        if left and k >= self.due[-left]:
            if self._future is not None:
                self._wait()
            else:
                while self.todo and k >= self.due[-len(self.todo)]:
                    self._next_chunk()

    def complete(self) -> EpisodePrefetch:
        """Prepare what is left (the autoreset came early) and return self."""
        self._wait()
        while self.todo:
            self._next_chunk()
        return self

    def discard(self) -> None:
        """Stop (after the chunk in progress) and put every generator drawn from back in its state before."""
        self._cancel.set()
        self._wait()
        for i, state in self.saved.items():
            self.rngs[i].bit_generator.state = state
        self.saved.clear()
        self.todo.clear()

    def _wait(self) -> None:
        """Wait for the worker (re-raising what it raised); afterwards everything runs on this thread."""
        future, self._future = self._future, None
        if future is not None:
            future.result()

    def _run(self) -> None:
        while self.todo and not self._cancel.is_set():
            self._next_chunk()

    def _next_chunk(self) -> None:
        cols = self.todo[0]
        rngs = [self.rngs[i] for i in cols]
        for i, g in zip(cols, rngs, strict=True):
            self.saved[int(i)] = g.bit_generator.state
        d = sample_batch(self.plant, rngs, None, self.Q, cols)
        self.speed[cols], self.gd[cols], self.road_class[cols] = d.speed, d.gd_n0, d.road_class
        self.const[cols], self.noise_std[cols] = d.const, d.noise_std
        if self.O is not None:
            self.O[:, cols] = d.offset
        self.todo.pop(0)

    def __getstate__(self) -> dict[str, Any]:
        """A copy holds no worker: the prefetch is finished first (the copy and the original then agree)."""
        self._wait()
        while self.todo:
            self._next_chunk()
        state = self.__dict__.copy()
        del state["_cancel"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._cancel = threading.Event()
