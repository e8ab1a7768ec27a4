"""Reusable work arrays for the road synthesis of :mod:`road_env.road.wheels`, one set per thread.

A vector environment synthesises the next episodes of its cars while it steps (:mod:`road_env.envs.prefetch`),
32 cars at a time, and :func:`road_env.simulate.simulate` synthesises its records in chunks of 32 on worker
threads. Each chunk needs a few megabytes of intermediate arrays (uniforms, the Box–Muller buffers, half
spectra, roads). Allocating them fresh per chunk cost page faults that, inside the step loop, doubled the cost
of a chunk. :func:`synthesis_work` keeps the last set per thread, sized for an FFT length and a chunk size and
viewed per speed plan. The operations are the same in the same order, so the roads are bit-identical with or
without it.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .wheels import SpeedPlan, WheelGeometry

__all__ = ["SynthesisWork", "synthesis_work"]


@dataclass(frozen=True, eq=False)
class SynthesisWork:
    """Reusable work arrays for synthesising up to :attr:`size` records with FFT length :attr:`n_fft` (any
    spacing): the uniforms, the float64/float32 buffers of :func:`~road_env.road.gaussian.polar_parts` and the
    coherence mix (flat storage, viewed per plan by :meth:`uniforms`, :meth:`polar`, :meth:`mix`), half spectra
    ``spectra`` (size, n_c, n_bins) and roads ``roads`` (size, n_c, n_fft). Reusing them keeps a synthesis free
    of allocations (fresh large arrays cost page faults, which dominated the environments' resets while they
    step)."""

    n_fft: int
    n_tracks: int
    _u: NDArray[np.float64]
    _r64: NDArray[np.float64]
    _f32: NDArray[np.float32]
    spectra: NDArray[np.complex128]
    roads: NDArray[np.float64]

    @classmethod
    def of(cls, geometry: WheelGeometry, n_fft: int, m: int) -> SynthesisWork:
        """Work arrays for up to ``m`` records of FFT length ``n_fft``."""
        cells = m * geometry.n_tracks * (n_fft // 2 + 1)  # at most n_bins in-band bins per track
        return cls(
            n_fft,
            geometry.n_tracks,
            np.empty(2 * cells),
            np.empty(cells),
            np.empty((4, cells), dtype=np.float32),
            np.zeros((m, geometry.n_corners, n_fft // 2 + 1), dtype=np.complex128),
            np.empty((m, geometry.n_corners, n_fft)),
        )

    @property
    def size(self) -> int:
        """The most records it holds."""
        return self.spectra.shape[0]

    def uniforms(self, plan: SpeedPlan, n: int) -> NDArray[np.float64]:
        """A C-contiguous (n, n_tracks, n_in, 2) view for the uniforms of ``n`` records at ``plan``."""
        shape = (n, self.n_tracks, plan.n_in, 2)
        return self._u[: math.prod(shape)].reshape(shape)

    def polar(self, plan: SpeedPlan, n: int) -> tuple[NDArray[Any], ...]:
        """The four (n, n_tracks, n_in) buffers of :func:`~road_env.road.gaussian.polar_parts`."""
        shape = (n, self.n_tracks, plan.n_in)
        k = math.prod(shape)
        return (self._r64[:k].reshape(shape), *(b[:k].reshape(shape) for b in self._f32[:3]))

    def mix(self, plan: SpeedPlan, n: int) -> NDArray[np.float32]:
        """A (n, n_in) float32 buffer for the coherence mix."""
        return self._f32[3, : n * plan.n_in].reshape(n, plan.n_in)


_WORK = threading.local()


def synthesis_work(geometry: WheelGeometry, n_fft: int, m: int) -> SynthesisWork:
    """This thread's :class:`SynthesisWork` for up to ``m`` records of FFT length ``n_fft``: the last one is
    kept, so that repeated syntheses (environment resets, the chunks of a simulation) allocate nothing."""
    work = getattr(_WORK, "work", None)
    if (
        work is None
        or work.n_fft != n_fft
        or work.size < m
        or work.spectra.shape[1] != geometry.n_corners
        or work.n_tracks != geometry.n_tracks
    ):
        work = _WORK.work = SynthesisWork.of(geometry, n_fft, m)
    return work
