"""Gaussian draws for road synthesis and sensor noise: the Box–Muller transform of uniform pairs.

Why not ``Generator.standard_normal``: on the 2-core reference machine NumPy's ziggurat costs about 10 ns per
normal, while a uniform double costs about 2 ns and the transcendental functions below run vectorised (SIMD), so
the transform costs about 3.5 ns per normal. Synthesising a road and its sensor noise draws about four normals per
time sample and record, so with ``standard_normal`` the draws would be the largest single cost of a simulation
or an environment reset.

Method
------
From a pair of independent uniforms ``(u, v)`` on [0, 1), ``r = √(−2 ln(1 − u))`` and ``θ = 2π v`` give
``r·cos θ`` and ``r·sin θ``, two independent N(0, 1) numbers (Box & Muller, 1958) — an exact transform, not an
approximation; equivalently ``r·e^{iθ}`` is a standard complex Gaussian with independent N(0, 1) real and
imaginary parts (the coefficient of one FFT bin). The radius comes from a float64 uniform (53
random bits, so ``1 − u`` resolves tails beyond 8 σ) in float64 and then rounded to float32; the angle is
rounded to float32 (24 bits of phase) before its cosine and sine, which float32 makes about ten times faster.
Each normal then carries a rounding error below 1e-6 of its pair's radius (the float32 angle: ≤ 6e-7 rad;
tested against the float64 transform), far below any statistic a road or a noise record can resolve. Everything computed from the draws afterwards
(spectra, roads, responses) is float64.

Streams are *prefix-stable*: the uniforms are drawn as pairs ``(n, 2)`` in row order and each pair gives two
consecutive normals, so the first ``m`` normals of a longer draw equal a draw of ``m`` (an environment episode's
``T + 1`` noise samples start with the batch simulation's ``T``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "complex_from_uniforms",
    "complex_normals",
    "derived_generator",
    "keyed_generator",
    "noise_key",
    "polar_parts",
    "standard_normals",
]

_TWO_PI32 = np.float32(2.0 * math.pi)


def polar_parts(
    u: NDArray[np.float64],
    scale: NDArray[np.float32] | float | None = None,
    work: tuple[NDArray[Any], ...] | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """``(scale·r·cos θ, scale·r·sin θ)`` in float32 from uniform pairs ``u`` (..., 2): two independent N(0, 1)
    arrays of shape ``u.shape[:-1]`` (times ``scale``, broadcasting against that shape).

    ``work``: optional buffers of shape ``u.shape[:-1]`` — one float64 and three float32 ``(r, re, im)`` — that
    the computation runs in (the same operations in the same order, so the same numbers); ``re`` and ``im``
    are then the results."""
    if work is None:
        shape = u.shape[:-1]
        work = (np.empty(shape), *(np.empty(shape, dtype=np.float32) for _ in range(3)))  # type: ignore[assignment]
    r64, r, re, th = work  # type: ignore[misc]
    # float64: exact near 0, ~1e-16 near 1 (ln(1 − u) ≈ −u stays accurate)
    np.subtract(1.0, u[..., 0], out=r64)
    np.log(r64, out=r64)
    r64 *= -2.0
    np.sqrt(r64, out=r64)
    np.copyto(r, r64, casting="same_kind")  # rounded to float32
    if scale is not None:
        r *= scale
    np.copyto(th, u[..., 1], casting="same_kind")
    th *= _TWO_PI32
    np.cos(th, out=re)
    re *= r
    np.sin(th, out=th)
    th *= r
    return re, th


def complex_from_uniforms(u: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Standard complex Gaussians (real and imaginary parts iid N(0, 1)) from uniform pairs ``u`` (..., 2)."""
    re, im = polar_parts(u)
    out = np.empty(re.shape, dtype=np.complex128)
    out.real, out.imag = re, im
    return out


def complex_normals(rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray[np.complex128]:
    """``shape`` standard complex Gaussians (real and imaginary parts iid N(0, 1)) from ``rng``."""
    return complex_from_uniforms(rng.random((*shape, 2)))


def standard_normals(rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``shape`` iid N(0, 1) numbers from ``rng`` in C order, prefix-stable (see the module docstring)."""
    n = math.prod(shape)
    re, im = polar_parts(rng.random(((n + 1) // 2, 2)))
    out = np.empty((re.size, 2))
    out[:, 0], out[:, 1] = re, im
    return out.reshape(-1)[:n].reshape(shape)


def noise_key(rng: np.random.Generator) -> int:
    """One 64-bit draw of ``rng`` (one raw output of its bit generator): the key of a derived generator."""
    return int(rng.bit_generator.random_raw())


def keyed_generator(key: int) -> np.random.Generator:
    """The PCG64 generator of a key from :func:`noise_key`."""
    return np.random.Generator(np.random.PCG64(key))


def derived_generator(rng: np.random.Generator) -> np.random.Generator:
    """A new generator keyed by one draw of ``rng`` (its only draw from ``rng``).

    The sensor noise of an episode or a batch comes from such a generator: its key is always drawn, the noise
    only when needed, so the stream of ``rng`` — and every later road — does not depend on the noise level, and
    noise-free runs draw no noise at all.
    """
    return keyed_generator(noise_key(rng))
