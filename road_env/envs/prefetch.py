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
    machine with a free core the synthesis leaves the stepping thread. The worker runs ahead of the schedule
    below; a step that finds a due chunk the worker has not started prepares it itself. The synthesis calls
    BLAS only for tiny products (the noise level's interpolation, far below OpenBLAS's threading threshold):
    its FFTs are pocketfft's, the rest elementwise NumPy.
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

import bisect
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
    worker thread if given, else on the caller's thread as :meth:`advance` is called.

    Each chunk draws only from its own sub-environments' generators and writes only their columns, so the
    chunks are independent: whichever thread prepares a chunk, and in whatever order, the episodes are the
    same. A chunk is claimed (under a lock) by exactly one thread. When a step finds a chunk due that the
    worker has not claimed yet (the worker got no core: a loaded machine), the step prepares it itself, as
    ``"inline"`` would, instead of waiting for the worker.
    """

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
        #: chunks nobody has claimed yet
        self.todo = [np.arange(c0, min(c0 + CHUNK, n)) for c0 in range(0, n, CHUNK)]
        span = max(horizon - 1, 1)
        self.due = [1 + (c * span) // len(self.todo) for c in range(len(self.todo))]  # step of chunk c
        self.saved: dict[int, object] = {}
        self.speed = np.zeros(n)
        self.gd = np.zeros(n)
        self.road_class = np.empty(n, dtype=object)
        self.const = np.zeros((n, plant.n_obs))
        self.noise_std = np.zeros((n, plant.n_obs))
        self._init_sync()
        self._stopped = pool is None
        self._future: Future[None] | None = pool.submit(self._run) if pool is not None else None

    def _init_sync(self) -> None:
        self._done = 0  # chunks written
        self._stopped = False  # the worker has returned (or raised)
        self._cond = threading.Condition()  # guards todo, _done; notified when a chunk is written
        self._cancel = threading.Event()

    def matches(self, rngs: Sequence[np.random.Generator | None]) -> bool:
        """Whether the sub-environments still hold the generators the prefetch draws from."""
        return len(rngs) == len(self.rngs) and all(a is b for a, b in zip(rngs, self.rngs, strict=True))

    def advance(self, k: int) -> None:
        """Make sure the chunks due by step ``k`` of the current episodes are prepared."""
        due = self.due
        if self._done < len(due) and k >= due[self._done]:  # rarely true when the worker runs ahead
            self._until(bisect.bisect_right(due, k))

    def complete(self) -> EpisodePrefetch:
        """Prepare what is left (the autoreset came early) and return self."""
        self._until(len(self.due))
        self._wait()
        return self

    def discard(self) -> None:
        """Stop (after the chunk in progress) and put every generator drawn from back in its state before. What
        the worker raised is dropped with its episodes (a reset that draws them again raises it again)."""
        self._cancel.set()
        with self._cond:
            self.todo.clear()
        future, self._future = self._future, None
        if future is not None:
            future.exception()  # waits
        for i, state in self.saved.items():
            self.rngs[i].bit_generator.state = state
        self.saved.clear()

    def _until(self, needed: int) -> None:
        """Return once ``needed`` chunks are written, preparing unclaimed ones on this thread."""
        while True:
            with self._cond:
                if self._done >= needed:
                    return
                if not self.todo:  # the rest is in the worker's hands
                    self._cond.wait_for(lambda: self._done >= needed or self._stopped)
                    if self._done >= needed:
                        return
                    break
                cols = self.todo.pop(0)
            self._chunk(cols)
        self._wait()  # the worker stopped short: re-raise what it raised
        raise RuntimeError("the prefetch worker stopped before preparing every chunk")

    def _wait(self) -> None:
        """Wait for the worker to stop (re-raising what it raised)."""
        future, self._future = self._future, None
        if future is not None:
            future.result()

    def _run(self) -> None:
        try:
            while not self._cancel.is_set():
                with self._cond:
                    if not self.todo:
                        return
                    cols = self.todo.pop(0)
                self._chunk(cols)
        finally:
            with self._cond:
                self._stopped = True
                self._cond.notify_all()

    def _chunk(self, cols: np.ndarray) -> None:
        rngs = [self.rngs[i] for i in cols]
        for i, g in zip(cols, rngs, strict=True):
            self.saved[int(i)] = g.bit_generator.state
        d = sample_batch(self.plant, rngs, None, self.Q, cols)
        self.speed[cols], self.gd[cols], self.road_class[cols] = d.speed, d.gd_n0, d.road_class
        self.const[cols], self.noise_std[cols] = d.const, d.noise_std
        if self.O is not None:
            self.O[:, cols] = d.offset
        with self._cond:
            self._done += 1
            self._cond.notify_all()

    def __getstate__(self) -> dict[str, Any]:
        """A copy holds no worker: the prefetch is finished first (the copy and the original then agree)."""
        if not self._cancel.is_set():
            self.complete()
        self._wait()
        state = self.__dict__.copy()
        for key in ("_cond", "_cancel", "_future"):
            del state[key]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        done = self._done
        self._init_sync()
        self._done, self._stopped = done, True
        self._future = None
