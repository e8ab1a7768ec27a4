"""Seeded datasets of (sensor signals, front-left road) records from the batch simulation.

Training and held-out records come from independent random streams: a split's stream is
``np.random.SeedSequence([seed, SPLIT_IDS[split]])``, so for one ``seed`` the ``train``, ``validation`` and
``test`` records never share a stream (:func:`split_seed_sequence` asserts it), and every record of a split has
its own road.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from road_env.road import DEFAULT_BAND, ISO_CLASSES
from road_env.simulate import SimulationResult, simulate
from road_env.vehicle import FullCarParams, HalfCarParams, QuarterCarParams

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
    assert seq.generate_state(4).tobytes() not in others, "split streams must be disjoint"
    return seq


@dataclass(frozen=True)
class DatasetSpec:
    """What to simulate: sensors, conditions, record length, noise (DESIGN §7)."""

    sensors: tuple[str, ...] = ("heave_acc", "pitch_acc")
    road_classes: tuple[str, ...] = ("B",)
    speeds_kmh: tuple[float, float] | float = 60.0
    noise: float = 0.0
    duration_s: float = 12.5
    dt: float = 0.01
    model: str = "full"
    vehicle: FullCarParams | HalfCarParams | QuarterCarParams | None = None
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
    """Simulate ``n_records`` records for ``spec``; classes are drawn uniformly from ``spec.road_classes`` and
    speeds uniformly from ``spec.speeds_kmh`` (a (low, high) range) or fixed (a number)."""
    rng = np.random.default_rng(split_seed_sequence(seed, split))
    classes = tuple(rng.choice(spec.road_classes, size=n_records))
    if isinstance(spec.speeds_kmh, (int, float)):
        speeds: np.ndarray = np.full(n_records, float(spec.speeds_kmh))
    else:
        lo, hi = spec.speeds_kmh
        speeds = rng.uniform(lo, hi, size=n_records)
    sim = simulate(
        spec.model,
        vehicle=spec.vehicle,
        road_class=classes,
        speed_kmh=tuple(speeds),
        duration_s=spec.duration_s,
        dt=spec.dt,
        channels=spec.sensors,
        sensor_noise=spec.noise,
        n_records=n_records,
        seed=rng,
        band=spec.band,
    )
    target = sim.corner_names.index(spec.target) if spec.target in sim.corner_names else 0
    return Dataset(u=sim.channels, y=sim.road[..., target], sim=sim, split=split, seed=seed, spec=spec)
