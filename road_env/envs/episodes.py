"""Episode sampling for many environments at once, written straight into the time-major buffers they step on.

Each environment keeps its own generator and draws, in the order fixed by :mod:`road_env.envs.plant`: class
(if several), speed (if a range: uniform in km/h, the configured unit, then converted to m/s once), its road's
uniforms, the sensor-noise key, then (only if ``sensor_noise > 0``) the noise from the keyed generator.
``reset(options=...)`` is validated here too (:func:`parse_reset_options`): one class and/or one speed [km/h],
converted to m/s once. Environments that reset together at one speed share the rest of the work:
the spectra, one ``irfft`` per road row and the bin tables (:mod:`road_env.road.wheels`), in chunks of
:data:`CHUNK` environments that stay in cache, each chunk's roads transposed into the (T+1, n_c, n_env)
buffer. The arithmetic is elementwise over environments, so an environment's episode is bit-identical whether
it is drawn alone (the single environment) or with a thousand others (the vector environment).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from road_env.envs.config import EnvConfig
from road_env.road import RoadProfile, gd_n0
from road_env.road.gaussian import keyed_generator, noise_key, standard_normals
from road_env.road.synthesis_work import synthesis_work
from road_env.road.wheels import (
    WheelGeometry,
    corner_roads,
    profile_wheel_roads,
    road_spectra,
    speed_plan,
)
from road_env.validation import check_param, kmh_to_m_s

__all__ = ["CHUNK", "RESET_OPTIONS", "EpisodeDraws", "EpisodeSource", "draw_class_and_speed", "parse_reset_options",
           "sample_batch"]  # fmt: skip

#: Keys accepted in ``reset(options=...)``: one class and/or one speed [km/h] for that episode.
RESET_OPTIONS: tuple[str, ...] = ("road_class", "speed_kmh")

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


class EpisodeSource(Protocol):
    """What :func:`sample_batch` reads of an environment's plant (:class:`~road_env.envs.plant.Plant`)."""

    config: EnvConfig
    n_steps: int
    dt: float
    n_obs: int
    speed_index: int | None
    band: tuple[float, float]
    geometry: WheelGeometry
    road_profile: RoadProfile | None
    profile_class: str
    profile_gd: float

    def noise_std(self, gd: float, speed: float) -> np.ndarray: ...


def parse_reset_options(options: Mapping[str, Any] | None) -> tuple[str | None, float | None]:
    """``reset`` options as ``(road_class or None, speed [m/s] or None)``: ``road_class`` one ISO class,
    ``speed_kmh`` one speed [km/h] in :data:`~road_env.validation.PARAMETER_CONSTRAINTS`' range; other keys
    raise ``ValueError`` listing the valid ones."""
    if options is None:
        return None, None
    if not isinstance(options, Mapping):
        raise ValueError(
            f"reset options must be a dict with keys from {list(RESET_OPTIONS)}, got {options!r}"
        )
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; valid options: {list(RESET_OPTIONS)}")
    cls = options.get("road_class")
    if cls is not None:
        gd_n0(cls)
    speed = options.get("speed_kmh")
    if speed is not None:
        speed = kmh_to_m_s(check_param("speed_kmh", speed, "reset option speed_kmh"))
    return cls, speed


def draw_class_and_speed(
    rng: np.random.Generator, config: EnvConfig, cls_opt: str | None, speed_opt: float | None
) -> tuple[str, float]:
    """An episode's class and speed [m/s], its first draws (made only where there is a choice): the class
    uniformly among ``config.road_class``, the speed uniformly in ``config.speed_kmh`` [km/h]; ``cls_opt`` and
    ``speed_opt`` [m/s] (from :func:`parse_reset_options`) replace the draw."""
    classes: tuple[str, ...] = config.road_class  # type: ignore[assignment]
    if cls_opt is not None:
        road_class = cls_opt
    elif len(classes) > 1:
        road_class = classes[int(rng.integers(len(classes)))]
    else:
        road_class = classes[0]
    if speed_opt is not None:
        return road_class, speed_opt
    low, high = config.speed_kmh  # type: ignore[misc]
    if high > low:
        return road_class, kmh_to_m_s(float(rng.uniform(low, high)))
    return road_class, config.speed_range[0]


def _write_time_major(Q: np.ndarray, cols: np.ndarray, roads: np.ndarray) -> None:
    """``Q[:, :, cols] = roads[:, :, :T+1]`` transposed (``roads`` (m, n_c, N), a chunk in cache)."""
    contiguous = cols.size and cols[-1] - cols[0] == cols.size - 1
    dest = slice(int(cols[0]), int(cols[-1]) + 1) if contiguous else cols
    Q[:, :, dest] = roads[:, :, : Q.shape[0]].transpose(2, 1, 0)


def sample_batch(
    plant: EpisodeSource,
    rngs: Sequence[np.random.Generator],
    options: Mapping[str, Any] | None,
    Q: np.ndarray,
    cols: np.ndarray,
) -> EpisodeDraws:
    """Draw one episode per generator ``rngs[j]`` for the environments ``cols[j]`` and write its road into
    ``Q[:, :, cols[j]]`` (``Q`` (T+1, n_c, n_env)); the rest is returned (:class:`EpisodeDraws`)."""
    opts = parse_reset_options(options)
    profile = plant.road_profile
    if profile is not None:
        if opts[0] is not None:
            raise ValueError(
                "reset option road_class does not apply: the environment drives its road_profile"
            )
        opts = (plant.profile_class, opts[1])  # no class draw: the profile is the road
    drawn = [draw_class_and_speed(rng, plant.config, *opts) for rng in rngs]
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
    plant: EpisodeSource,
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
