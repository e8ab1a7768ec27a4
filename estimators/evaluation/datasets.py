"""Seeded records of (sensor signals, front-left road) from the batch simulation — the one record generator
that training, evaluation and the P1 / P2 protocols share.

Training and held-out records come from independent random streams: a split's stream is
``np.random.SeedSequence([seed, SPLIT_IDS[split]])`` and chunk ``i`` of a split is its ``i``-th child
(:func:`chunk_seed`), so for one ``seed`` the ``train``, ``validation`` and ``test`` records never share a
stream (:func:`split_seed_sequence` asserts it), and every record has its own road.

>>> rng = np.random.default_rng(chunk_seed(0, "test", 0))
>>> rec = simulate_records(rng, 2, sensors=("heave_acc", "pitch_acc"), road_classes="B", speeds_kmh=60.0,
...                        duration_s=2.0)
>>> rec.u.shape, rec.y.shape, rec.classes
((2, 200, 2), (2, 200), ('B', 'B'))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from road_env.road import DEFAULT_BAND, ISO_CLASSES
from road_env.simulate import SimulationResult, simulate
from road_env.validation import kmh_to_m_s
from road_env.vehicle import FullCarParams, HalfCarParams, QuarterCarParams

__all__ = [
    "PAPER_7_CHANNELS",
    "SPLIT_IDS",
    "Dataset",
    "DatasetSpec",
    "Records",
    "chunk_seed",
    "make_dataset",
    "simulate_records",
    "split_seed_sequence",
]

SPLIT_IDS = {"train": 0, "validation": 1, "test": 2}
PAPER_7_CHANNELS = (
    "wheel_acc_LF",
    "wheel_acc_RF",
    "wheel_acc_LR",
    "wheel_acc_RR",
    "heave_acc",
    "roll_acc",
    "pitch_acc",
)
"""The 7-channel variant of P1: the accelerations of all seven degrees of freedom."""

Vehicle = FullCarParams | HalfCarParams | QuarterCarParams


def split_seed_sequence(seed: int, split: str) -> np.random.SeedSequence:
    """The random stream of ``split`` ("train", "validation", "test") for a dataset ``seed``."""
    if split not in SPLIT_IDS:
        raise ValueError(f"unknown split {split!r}; valid splits: {list(SPLIT_IDS)}")
    seq = np.random.SeedSequence([int(seed), SPLIT_IDS[split]])
    others = {
        np.random.SeedSequence([int(seed), i]).generate_state(4).tobytes()
        for s, i in SPLIT_IDS.items()
        if s != split
    }
    if seq.generate_state(4).tobytes() in others:  # pragma: no cover - SeedSequence guarantees it
        raise RuntimeError("split streams must be disjoint")
    return seq


def chunk_seed(seed: int, split: str, i: int) -> np.random.SeedSequence:
    """The stream of chunk ``i`` of ``split``: the ``i``-th child of :func:`split_seed_sequence`."""
    parent = split_seed_sequence(seed, split)
    return np.random.SeedSequence(parent.entropy, spawn_key=(*parent.spawn_key, i))


@dataclass(frozen=True, eq=False)
class Records:
    """Simulated records: ``u`` (n, T, n_sensors) [SI], ``y`` (n, T) road under the target wheel [m], speeds
    (n,) [m/s], classes, and the whole simulation (other channels, distances, states)."""

    u: np.ndarray
    y: np.ndarray
    speeds_mps: np.ndarray
    classes: tuple[str, ...]
    sim: SimulationResult


def simulate_records(
    rng: np.random.Generator,
    n: int,
    *,
    sensors: Sequence[str],
    road_classes: str | Sequence[str],
    speeds_kmh: float | tuple[float, float],
    noise: float = 0.0,
    duration_s: float = 60.0,
    dt: float = 0.01,
    model: str = "full",
    vehicle: Vehicle | str | None = None,
    band: Sequence[float] = DEFAULT_BAND,
    target: str = "LF",
) -> Records:
    """Simulate ``n`` records with ``rng``.

    Draw order (fixed, so a seed reproduces its records): the classes, when ``road_classes`` is a sequence
    (uniform; a single class string is not drawn); the speeds, when ``speeds_kmh`` is a ``(low, high)`` range
    [km/h] (uniform; a number is not drawn); then the simulation's own draws (roads, noise).
    """
    if isinstance(road_classes, str):
        classes: tuple[str, ...] = (road_classes,) * n
    else:
        classes = tuple(str(c) for c in rng.choice(tuple(road_classes), size=n))
    if isinstance(speeds_kmh, (int, float, np.floating)):
        speeds = np.full(n, float(speeds_kmh))
    else:
        lo, hi = speeds_kmh
        speeds = rng.uniform(float(lo), float(hi), size=n)
    sim = simulate(
        model,
        vehicle=vehicle,
        road_class=classes,
        speed_kmh=tuple(float(v) for v in speeds),
        duration_s=duration_s,
        dt=dt,
        channels=tuple(sensors),
        sensor_noise=noise,
        n_records=n,
        seed=rng,
        band=band,
    )
    col = sim.corner_names.index(target) if target in sim.corner_names else 0
    return Records(sim.channels, sim.road[..., col], kmh_to_m_s(speeds), classes, sim)


@dataclass(frozen=True)
class DatasetSpec:
    """What to simulate: sensors, conditions, record length, noise (``docs/protocols.md``)."""

    sensors: tuple[str, ...] = ("heave_acc", "pitch_acc")
    road_classes: tuple[str, ...] = ("B",)
    speeds_kmh: tuple[float, float] | float = 60.0
    noise: float = 0.0
    duration_s: float = 12.5
    dt: float = 0.01
    model: str = "full"
    vehicle: Vehicle | None = None
    band: tuple[float, float] = DEFAULT_BAND
    target: str = field(default="LF")

    def __post_init__(self) -> None:
        bad = [c for c in self.road_classes if c not in ISO_CLASSES]
        if bad or not self.road_classes:
            raise ValueError(
                f"road_classes must be a non-empty subset of {ISO_CLASSES}, got {self.road_classes}"
            )


@dataclass(frozen=True, eq=False)
class Dataset:
    """Records as arrays: ``u`` (n_rec, T, n_sensors) [SI], ``y`` (n_rec, T) front-left road [m], plus the
    simulation (for references, distances and metadata) and the seed stream it came from."""

    u: np.ndarray
    y: np.ndarray
    sim: SimulationResult
    split: str
    seed: int
    spec: DatasetSpec

    def records(self) -> list[tuple[np.ndarray, np.ndarray]]:
        return [(self.u[i], self.y[i]) for i in range(self.u.shape[0])]


def make_dataset(spec: DatasetSpec, n_records: int, *, seed: int = 0, split: str = "train") -> Dataset:
    """Simulate ``n_records`` records for ``spec`` from the ``split`` stream of ``seed``; classes are drawn
    uniformly from ``spec.road_classes``, speeds uniformly from ``spec.speeds_kmh`` (a (low, high) range) or
    fixed (a number)."""
    rng = np.random.default_rng(split_seed_sequence(seed, split))
    rec = simulate_records(
        rng,
        n_records,
        sensors=spec.sensors,
        road_classes=tuple(spec.road_classes),
        speeds_kmh=spec.speeds_kmh,
        noise=spec.noise,
        duration_s=spec.duration_s,
        dt=spec.dt,
        model=spec.model,
        vehicle=spec.vehicle,
        band=spec.band,
        target=spec.target,
    )
    return Dataset(u=rec.u, y=rec.y, sim=rec.sim, split=split, seed=seed, spec=spec)
