"""Training at scale for the deployable (P2) road estimator: many independently seeded records across road
classes A–E, speeds 30–100 km/h and sensor-noise levels, streamed chunk by chunk into the Wiener normal
equations, with a tqdm progress bar, an atomic checkpoint after every chunk and ``resume``.

The training records come from the ``train`` split streams of :mod:`estimators.evaluation.datasets` (chunk ``i``
uses :func:`~estimators.evaluation.datasets.chunk_seed` ``(seed, "train", i)``); held-out scoring uses the
``test`` split, so training and test roads never share a stream (:func:`assert_disjoint_seeds`).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from estimators.evaluation.datasets import chunk_seed, simulate_records
from estimators.evaluation.metrics import score_records
from estimators.models.base import torch_single_thread
from estimators.models.io import load_checkpoint, save_checkpoint
from estimators.models.wiener import WienerEstimator, WienerStats
from road_env.parallel import Engine
from road_env.road import ISO_CLASSES
from road_env.validation import kmh_to_m_s

__all__ = [
    "TrainConfig",
    "assert_disjoint_seeds",
    "chunk_records",
    "chunk_stats",
    "held_out_scores",
    "train_estimator",
]

CHECKPOINT_KIND = "WienerTrainingCheckpoint"


@dataclass(frozen=True)
class TrainConfig:
    """What ``road-env train-estimator`` trains (all of it is stored in the checkpoint and the model's JSON).

    ``hours`` of driving in records of ``record_s`` seconds, ``chunk`` records per checkpoint; classes drawn
    uniformly from ``road_classes``, speeds uniformly in ``speeds_kmh`` [km/h], noise levels (fraction of each
    channel's RMS) cycled per chunk from ``noises``.
    """

    sensors: tuple[str, ...] = ("heave_acc", "pitch_acc")
    lag_s: float = 0.5
    hours: float = 1.0
    seed: int = 0
    road_classes: tuple[str, ...] = ("A", "B", "C", "D", "E")
    speeds_kmh: tuple[float, float] = (30.0, 100.0)
    noises: tuple[float, ...] = (0.0, 0.05)
    record_s: float = 60.0
    chunk: int = 8
    window_s: float = 12.0
    speed_degree: int = 0
    row_stride: int = 3
    dense_s: float = 1.0
    block: int = 5
    dt: float = 0.01
    model: str = "full"
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        bad = [c for c in self.road_classes if c not in ISO_CLASSES]
        if bad or not self.road_classes:
            raise ValueError(
                f"road_classes must be a non-empty subset of {ISO_CLASSES}, got {self.road_classes}"
            )
        if not self.hours > 0:
            raise ValueError(f"hours must be > 0, got {self.hours!r}")
        lo, hi = self.speeds_kmh
        if not 0 < lo <= hi:
            raise ValueError(
                f"speeds_kmh must be (low, high) with 0 < low <= high [km/h], got {self.speeds_kmh}"
            )
        if any(n < 0 for n in self.noises) or not self.noises:
            raise ValueError(f"noises must be non-empty fractions >= 0, got {self.noises}")
        if self.chunk < 1 or self.record_s <= 0:
            raise ValueError(f"chunk must be >= 1 and record_s > 0 [s], got {self.chunk}, {self.record_s}")

    @property
    def n_records(self) -> int:
        return max(1, math.ceil(self.hours * 3600.0 / self.record_s))

    @property
    def n_chunks(self) -> int:
        return math.ceil(self.n_records / self.chunk)

    def conditions(self) -> dict[str, Any]:
        """The training conditions a trained model carries (``training_conditions_``)."""
        return {
            "speeds_kmh": list(self.speeds_kmh),
            "road_classes": list(self.road_classes),
            "noises": list(self.noises),
            "dt": self.dt,
            "model": self.model,
            "hours": self.hours,
        }

    def as_json(self) -> dict[str, Any]:
        d = asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    def estimator(self) -> WienerEstimator:
        sensors = tuple(self.sensors) + (
            ("speed",) if self.speed_degree > 0 and "speed" not in self.sensors else ()
        )
        return WienerEstimator(
            sensors=sensors,
            lag_s=self.lag_s,
            window_s=self.window_s,
            speed_degree=self.speed_degree,
            row_stride=self.row_stride,
            dense_s=self.dense_s,
            block=self.block,
            dt=self.dt,
        )


def assert_disjoint_seeds(seed: int, n_train_chunks: int, n_test_chunks: int = 16) -> None:
    """Assert that no training chunk shares a random stream with a held-out (test or validation) chunk."""
    train = {chunk_seed(seed, "train", i).generate_state(4).tobytes() for i in range(n_train_chunks)}
    for split in ("test", "validation"):
        held = {chunk_seed(seed, split, i).generate_state(4).tobytes() for i in range(n_test_chunks)}
        assert not train & held, f"training and {split} seed streams overlap"


def chunk_records(
    cfg: TrainConfig, i: int, n: int, *, split: str = "train", noise: float | None = None, vehicle: Any = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Simulate chunk ``i`` of ``split``: inputs ``(n, T, n_sensors)``, front-left road ``(n, T)`` [m], speeds
    ``(n,)`` [m/s] and classes (``vehicle``: another car than ``cfg.model``'s default one)."""
    rec = simulate_records(
        np.random.default_rng(chunk_seed(cfg.seed, split, i)),
        n,
        sensors=cfg.estimator().sensors,
        road_classes=tuple(cfg.road_classes),
        speeds_kmh=tuple(cfg.speeds_kmh),
        noise=cfg.noises[i % len(cfg.noises)] if noise is None else noise,
        duration_s=cfg.record_s,
        dt=cfg.dt,
        model=cfg.model,
        vehicle=vehicle,
    )
    return rec.u, rec.y, rec.speeds_mps, list(rec.classes)


def _save_state(path: Path, cfg: TrainConfig, stats: WienerStats, done: int) -> None:
    meta = {"config": cfg.as_json(), "chunks_done": done, "n": stats.n, "n_records": stats.n_records}
    save_checkpoint(path, kind=CHECKPOINT_KIND, meta=meta, tensors=stats.tensors())


def _load_state(path: Path, cfg: TrainConfig) -> tuple[WienerStats, int]:
    meta, tensors = load_checkpoint(path, kind=CHECKPOINT_KIND, required_meta=("config", "chunks_done"))
    if meta["config"] != cfg.as_json():
        diff = {k: (meta["config"].get(k), v) for k, v in cfg.as_json().items() if meta["config"].get(k) != v}
        raise ValueError(f"checkpoint {path} was written for other settings (checkpoint, now): {diff}")
    stats = WienerStats(
        tensors["gram"].numpy().copy(), tensors["cross"].numpy().copy(), meta["n"], meta["n_records"]
    )
    return stats, int(meta["chunks_done"])


def chunk_stats(cfg: TrainConfig, i: int) -> WienerStats:
    """The normal-equation sums of training chunk ``i`` alone (a pure function of ``cfg`` and ``i``: any worker
    computes the same numbers)."""
    n = min(cfg.chunk, cfg.n_records - i * cfg.chunk)
    u, y, v, _ = chunk_records(cfg, i, n)
    est = cfg.estimator()
    with torch_single_thread():
        return est.accumulate(est.new_stats(), u, y, speed=v)


def _add_stats(total: WienerStats, part: WienerStats) -> None:
    """``total += part`` in place (chunks are added in chunk order, so the sums do not depend on the workers)."""
    total.gram += part.gram
    total.cross += part.cross
    total.n += part.n
    total.n_records += part.n_records


def _block_size(engine: Engine) -> int:
    """Chunks per map between checkpoints: 1 serially, a few per worker in parallel (a cluster: 64)."""
    if engine.serial:
        return 1
    return 64 if engine.address is not None else 4 * engine.workers


def train_estimator(
    cfg: TrainConfig,
    out: str | os.PathLike[str] | None = None,
    *,
    resume: bool = False,
    checkpoint: str | os.PathLike[str] | None = None,
    progress: bool = True,
    stop_after: int | None = None,
    keep_checkpoint: bool = False,
    engine: Engine | None = None,
) -> tuple[WienerEstimator | None, dict[str, Any]]:
    """Train the P2 estimator of ``cfg``; write it atomically to ``out`` if given.

    ``checkpoint`` (default ``out + ".ckpt"``) is rewritten atomically after every chunk; ``resume=True``
    continues from it (its settings must match ``cfg``). ``stop_after`` stops after that many chunks in this call
    (an interruption, for tests) and returns ``(None, info)``. The checkpoint is removed once the model is
    written, unless ``keep_checkpoint``. ``engine`` (:class:`road_env.parallel.Engine`, default serial) simulates
    and accumulates the chunks on Ray workers, a block of chunks per checkpoint; each chunk's sums are computed
    alone and added in chunk order, so the model is bit for bit the same on any number of workers.

    Returns the fitted estimator and ``info`` (``train_s`` [s], ``n_records``, ``hours``, ``chunks_done``).
    """
    ckpt = (
        Path(checkpoint)
        if checkpoint is not None
        else (Path(str(out) + ".ckpt") if out is not None else None)
    )
    est = cfg.estimator()
    stats, done = est.new_stats(), 0
    if resume:
        if ckpt is None or not ckpt.exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}")
        stats, done = _load_state(ckpt, cfg)
    assert_disjoint_seeds(cfg.seed, cfg.n_chunks)
    t0 = time.perf_counter()
    ran = 0
    engine = engine or Engine()
    with engine, torch_single_thread():
        bar = tqdm(
            total=cfg.n_chunks,
            initial=done,
            desc=f"train lag {cfg.lag_s:g}s",
            unit="chunk",
            disable=not progress,
        )
        i, step = done, _block_size(engine)
        while i < cfg.n_chunks:
            if stop_after is not None and ran >= stop_after:
                bar.close()
                return None, {"chunks_done": i, "train_s": time.perf_counter() - t0}
            n_block = min(step, cfg.n_chunks - i, *(() if stop_after is None else (stop_after - ran,)))
            block = range(i, i + n_block)
            # serial or on Ray, each chunk runs pinned to one thread, so the sums agree bit for bit
            parts = engine.map(chunk_stats, [(cfg, j) for j in block], star=True, progress=False)
            for part in parts:
                _add_stats(stats, part)
            i += n_block
            if ckpt is not None:
                _save_state(ckpt, cfg, stats, i)
            ran += n_block
            bar.update(n_block)
        bar.close()
        est.fit_stats(stats)
        est.training_conditions_ = cfg.conditions()
    info = {
        "train_s": time.perf_counter() - t0,
        "n_records": stats.n_records,
        "hours": stats.n_records * cfg.record_s / 3600.0,
        "chunks_done": cfg.n_chunks,
    }
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        est.save(out)
        if ckpt is not None and ckpt.exists() and not keep_checkpoint:
            ckpt.unlink()
    return est, info


def held_out_scores(
    est: WienerEstimator,
    cfg: TrainConfig,
    *,
    road_classes: tuple[str, ...] = ("B", "C"),
    speed_kmh: float = 60.0,
    noise: float = 0.05,
    n_records: int = 4,
    duration_s: float = 60.0,
    seed_offset: int = 0,
) -> dict[str, float]:
    """Mean P2 scores (causal band R, full-band R, band NRMSE) of ``est`` on fresh ``test``-split records."""
    preds, ys = [], []
    for k, cls in enumerate(road_classes):
        rec = simulate_records(
            np.random.default_rng(chunk_seed(cfg.seed, "test", 1000 + 31 * seed_offset + k)),
            n_records,
            sensors=est.sensors,
            road_classes=cls,
            speeds_kmh=speed_kmh,
            noise=noise,
            duration_s=duration_s,
            dt=cfg.dt,
            model=cfg.model,
        )
        preds += list(est.predict_batch(rec.u))
        ys += list(rec.y)
    return score_records(preds, ys, dt=cfg.dt, speed=kmh_to_m_s(speed_kmh), causal=True)
