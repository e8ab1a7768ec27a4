"""Episode sampling for many environments at once, written straight into the time-major buffers they step on.

Each environment keeps its own generator and draws, in the order fixed by :mod:`road_env.envs.plant`: class
(if several), speed (if a range), its road's uniforms, the sensor-noise key, then (only if ``sensor_noise > 0``)
the noise from the keyed generator. Environments that reset together at one speed share the rest of the work:
the spectra, one ``irfft`` per road row and the bin tables (:mod:`road_env.road.wheels`), in chunks of
:data:`CHUNK` environments that stay in cache, each chunk's roads transposed into the (T+1, n_c, n_env)
buffer. The arithmetic is elementwise over environments, so an environment's episode is bit-identical whether
it is drawn alone (the single environment) or with a thousand others (the vector environment).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from road_env.road import gd_n0
from road_env.road.gaussian import keyed_generator, noise_key, standard_normals
from road_env.road.synthesis_work import synthesis_work
from road_env.road.wheels import (
    corner_roads,
    profile_wheel_roads,
    road_spectra,
    speed_plan,
)

if TYPE_CHECKING:
    from road_env.envs.plant import Plant

__all__ = ["CHUNK", "EpisodeDraws", "sample_batch"]

#: Environments synthesised together (their spectra and roads stay in the L2 cache).
CHUNK = 32


@dataclass(frozen=True, eq=False)
class EpisodeDraws:
    """What :func:`sample_batch` drew besides the roads: per environment the class, speed [m/s], Gd(n0) [m³],
    the sensor-noise std per observed channel (n, n_obs) and, if any is nonzero, the noise offsets (T+1, n,
    n_obs) (speed column included); else ``offset`` is None and the offset is :attr:`const` (n, n_obs) (the
    speed column, zeros otherwise) at every sample."""

    road_class: tuple[str, ...]
    speed: np.ndarray
    gd_n0: np.ndarray
    noise_std: np.ndarray
    offset: np.ndarray | None
    const: np.ndarray


def _write_time_major(Q: np.ndarray, cols: np.ndarray, roads: np.ndarray) -> None:
    """``Q[:, :, cols] = roads[:, :, :T+1]`` transposed (``roads`` (m, n_c, N), a chunk in cache)."""
    contiguous = cols.size and cols[-1] - cols[0] == cols.size - 1
    dest = slice(int(cols[0]), int(cols[-1]) + 1) if contiguous else cols
    Q[:, :, dest] = roads[:, :, : Q.shape[0]].transpose(2, 1, 0)


def sample_batch(
    plant: Plant,
    rngs: Sequence[np.random.Generator],
    options: Mapping[str, Any] | None,
    Q: np.ndarray,
    cols: np.ndarray,
) -> EpisodeDraws:
    """Draw one episode per generator ``rngs[j]`` for the environments ``cols[j]`` and write its road into
    ``Q[:, :, cols[j]]`` (``Q`` (T+1, n_c, n_env)); the rest is returned (:class:`EpisodeDraws`)."""
    opts = plant.parse_options(options)
    profile = plant.road_profile
    if profile is not None:
        if opts[0] is not None:
            raise ValueError(
                "reset option road_class does not apply: the environment drives its road_profile"
            )
        opts = (plant.profile_class, opts[1])  # no class draw: the profile is the road
    drawn = [plant._class_and_speed(rng, *opts) for rng in rngs]
    n, T1, geo = len(rngs), plant.n_steps + 1, plant.geometry
    speed = np.array([v for _, v in drawn])
    cols = np.asarray(cols, dtype=np.intp)
    if profile is not None:
        gd = np.full(n, plant.profile_gd)
        for j, rng in enumerate(rngs):
            q = profile_wheel_roads(profile, geo, speed[j : j + 1], T1, plant.dt, [rng])
            _write_time_major(Q, cols[j : j + 1], q)
        return _finish(plant, rngs, drawn, speed, gd)
    gd = np.array([gd_n0(c) for c, _ in drawn])
    groups: dict[float, list[int]] = {}
    for j, v in enumerate(speed):
        groups.setdefault(float(v), []).append(j)
    for v, members in groups.items():
        dx = v * plant.dt
        n_fft = geo.fft_length(T1, np.array([dx]), plant.band)
        idx = np.array(members)
        plan = speed_plan(geo, dx, n_fft, plant.band)
        work = synthesis_work(geo, n_fft, min(CHUNK, idx.size))
        for c0 in range(0, idx.size, CHUNK):
            part = idx[c0 : c0 + CHUNK]
            u = work.uniforms(plan, part.size)
            for slot, j in enumerate(part):  # each environment's uniforms from its own generator
                rngs[j].random(out=u[slot])
            spectra = road_spectra(geo, plan, u, gd[part], work=work)
            _write_time_major(Q, cols[part], corner_roads(spectra, n_fft, out=work.roads[: part.size]))
    return _finish(plant, rngs, drawn, speed, gd)


def _finish(
    plant: Plant,
    rngs: Sequence[np.random.Generator],
    drawn: list[tuple[str, float]],
    speed: np.ndarray,
    gd: np.ndarray,
) -> EpisodeDraws:
    """Each episode's last draws (the noise key, then the noise if any) and the episodes' data."""
    n, T1 = len(rngs), plant.n_steps + 1
    keys = [noise_key(rng) for rng in rngs]  # drawn whatever the noise level
    std = np.array([plant.noise_std(g, s) for g, s in zip(gd, speed, strict=True)]).reshape(n, plant.n_obs)
    const = np.zeros((n, plant.n_obs))
    if plant.speed_index is not None:
        const[:, plant.speed_index] = speed
    offset = None
    if std.any():
        offset = np.empty((T1, n, plant.n_obs))
        for j, key in enumerate(keys):
            z = standard_normals(keyed_generator(key), (T1, plant.n_obs))
            np.multiply(z, std[j], out=offset[:, j])
        offset += const
    return EpisodeDraws(tuple(c for c, _ in drawn), speed, gd, std, offset, const)
