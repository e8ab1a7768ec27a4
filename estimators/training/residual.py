"""Training at scale for the neural road estimator (:class:`~estimators.models.neural_residual.NeuralResidualEstimator`)
and the gain-scheduled linear bank (:class:`~estimators.models.wiener_bank.WienerBankEstimator`).

Data: ``hours_linear`` of the linear car and ``hours_nonlinear`` of the nonlinear car (1 h each by default) (``vehicle="nonlinear"``),
records of ``record_s`` seconds over classes A–E, speeds uniform in 30–100 km/h, sensor noise cycled over
``noises`` per chunk, and every chunk on its own car: masses, inertias, spring, damper and tyre rates each drawn
uniformly within ±``param_spread`` of the paper's car (the nonlinear car's tables scale with its linear rates).
Chunk ``i`` uses the ``train`` split stream ``chunk_seed(seed, "train", CHUNK_OFFSET + i)``, disjoint from every
held-out stream (:func:`~estimators.training.wiener.assert_disjoint_seeds`).

The linear part is the shipped filter for the sensors and lag where one exists (so the neural estimator *starts*
as the default), else one trained like it. The residual is checkpointed after every epoch (network, Adam state,
epoch) and ``resume=True`` continues from the checkpoint; the records are re-simulated from their seeds.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from estimators.evaluation.datasets import chunk_seed, simulate_records
from estimators.models.io import load_checkpoint, save_checkpoint
from estimators.models.neural_residual import NeuralResidualEstimator
from estimators.models.wiener import WienerEstimator
from estimators.models.wiener_bank import WienerBankEstimator
from road_env.road import ISO_CLASSES
from road_env.vehicle import FullCarParams, NonlinearFullCarParams

from .wiener import TrainConfig, assert_disjoint_seeds, train_estimator

__all__ = [
    "CHUNK_OFFSET",
    "ResidualTrainConfig",
    "randomised_car",
    "train_bank",
    "train_neural",
    "training_data",
]

CHECKPOINT_KIND = "ResidualTrainingCheckpoint"
#: First train-split chunk index of this data set (the linear filters' training uses chunks 0, 1, …).
CHUNK_OFFSET = 5000
_SCALED = ("m", "Ix", "Iy", "m_unsprung", "k_tire", "k_susp", "c_susp")


@dataclass(frozen=True)
class ResidualTrainConfig:
    """What ``road-env train-estimator --kind neural|bank`` trains (stored in the checkpoint)."""

    sensors: tuple[str, ...] = ("heave_acc", "pitch_acc")
    lag_s: float = 0.0
    hours_linear: float = 1.0
    hours_nonlinear: float = 1.0
    seed: int = 0
    road_classes: tuple[str, ...] = ("A", "B", "C", "D", "E")
    speeds_kmh: tuple[float, float] = (30.0, 100.0)
    noises: tuple[float, ...] = (0.0, 0.025, 0.05)
    param_spread: float = 0.2
    record_s: float = 60.0
    chunk: int = 6
    epochs: int = 20
    channels: int = 8
    n_layers: int = 7
    learning_rate: float = 3e-3
    batch_size: int = 6
    n_bins: int = 3
    dt: float = 0.01

    def __post_init__(self) -> None:
        bad = [c for c in self.road_classes if c not in ISO_CLASSES]
        if bad or not self.road_classes:
            raise ValueError(
                f"road_classes must be a non-empty subset of {ISO_CLASSES}, got {self.road_classes}"
            )
        if self.hours_linear < 0 or self.hours_nonlinear < 0 or self.hours_linear + self.hours_nonlinear <= 0:
            raise ValueError(
                f"hours_linear and hours_nonlinear must be >= 0 with a positive sum, got "
                f"{self.hours_linear!r}, {self.hours_nonlinear!r}"
            )
        if not 0 <= self.param_spread < 1:
            raise ValueError(f"param_spread must be in [0, 1), got {self.param_spread!r}")
        if any(n < 0 for n in self.noises) or not self.noises:
            raise ValueError(f"noises must be non-empty fractions >= 0, got {self.noises}")

    def n_chunks(self, hours: float) -> int:
        return math.ceil(max(0, math.ceil(hours * 3600.0 / self.record_s)) / self.chunk)

    @property
    def chunks(self) -> list[bool]:
        """Per chunk: whether it is driven with the nonlinear car (nonlinear chunks first)."""
        return [True] * self.n_chunks(self.hours_nonlinear) + [False] * self.n_chunks(self.hours_linear)

    def as_json(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    def conditions(self) -> dict[str, Any]:
        return {
            "speeds_kmh": list(self.speeds_kmh),
            "road_classes": list(self.road_classes),
            "noises": list(self.noises),
            "dt": self.dt,
            "model": "full",
            "vehicles": ["linear", "nonlinear"],
            "param_spread": self.param_spread,
            "hours": self.hours_linear + self.hours_nonlinear,
        }


def randomised_car(rng: np.random.Generator, spread: float, nonlinear: bool) -> Any:
    """The paper's car with each of masses, inertias, tyre and suspension rates scaled by its own factor drawn
    uniformly in ``[1 − spread, 1 + spread]``; the nonlinear car around it when ``nonlinear``."""
    p = FullCarParams()
    kw: dict[str, Any] = {}
    for name in _SCALED:
        v = getattr(p, name)
        f = rng.uniform(1.0 - spread, 1.0 + spread, size=np.shape(v))
        kw[name] = tuple(float(x) for x in np.asarray(v) * f) if isinstance(v, tuple) else float(v * f)
    car = dataclasses.replace(p, **kw)
    return NonlinearFullCarParams(linear=car) if nonlinear else car


def training_data(cfg: ResidualTrainConfig, sensors: tuple[str, ...], *, progress: bool = True):
    """Simulate the training records: inputs ``(n, T, n_sensors)``, road ``(n, T)`` [m], speeds ``(n,)`` [m/s]."""
    kinds = cfg.chunks
    assert_disjoint_seeds(cfg.seed, CHUNK_OFFSET + len(kinds))
    us, ys, vs = [], [], []
    n_total = [
        math.ceil(cfg.hours_nonlinear * 3600 / cfg.record_s),
        math.ceil(cfg.hours_linear * 3600 / cfg.record_s),
    ]
    left = {True: n_total[0], False: n_total[1]}
    for i, nonlinear in enumerate(tqdm(kinds, desc="simulate", unit="chunk", disable=not progress)):
        rng = np.random.default_rng(chunk_seed(cfg.seed, "train", CHUNK_OFFSET + i))
        n = min(cfg.chunk, left[nonlinear])
        left[nonlinear] -= n
        car = randomised_car(rng, cfg.param_spread, nonlinear)
        rec = simulate_records(
            rng,
            n,
            sensors=sensors,
            road_classes=tuple(cfg.road_classes),
            speeds_kmh=tuple(cfg.speeds_kmh),
            noise=cfg.noises[i % len(cfg.noises)],
            duration_s=cfg.record_s,
            dt=cfg.dt,
            vehicle=car,
        )
        us.append(rec.u)
        ys.append(rec.y)
        vs.append(rec.speeds_mps)
    return np.concatenate(us), np.concatenate(ys), np.concatenate(vs)


def base_filter(sensors: tuple[str, ...], lag_s: float, seed: int = 0) -> WienerEstimator:
    """The shipped linear filter for ``sensors`` at ``lag_s`` [s], else one trained the same way (1 h)."""
    from estimators.defaults import default_entries, default_estimator

    if any(tuple(e["sensors"]) == sensors and abs(e["lag_s"] - lag_s) < 1e-9 for e in default_entries()):
        est = default_estimator(sensors, lag_s, kind="wiener")
        if isinstance(est, WienerEstimator):
            return est
    est, _ = train_estimator(TrainConfig(sensors=sensors, lag_s=lag_s, seed=seed), None, progress=False)
    return est


def _linear_settings(base: WienerEstimator) -> dict[str, Any]:
    return {k: v for k, v in base.get_params().items() if k not in ("sensors", "lag_s", "dt")}


def _opt_tensors(opt: torch.optim.Optimizer) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    sd = opt.state_dict()
    tensors = {f"opt.{i}.{k}": v for i, st in sd["state"].items() for k, v in st.items()}
    return {"param_groups": sd["param_groups"]}, tensors


def _opt_state(meta: dict[str, Any], tensors: dict[str, torch.Tensor]) -> dict[str, Any]:
    state: dict[int, dict[str, torch.Tensor]] = {}
    for name, t in tensors.items():
        if name.startswith("opt."):
            _, i, k = name.split(".", 2)
            state.setdefault(int(i), {})[k] = t
    return {"state": state, "param_groups": meta["param_groups"]}


def train_neural(
    cfg: ResidualTrainConfig,
    out: str | os.PathLike[str] | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    stop_after: int | None = None,
    data: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[NeuralResidualEstimator | None, dict[str, Any]]:
    """Train the neural estimator of ``cfg`` (checkpoint ``out + ".ckpt"`` after every epoch; ``resume``
    continues from it; ``stop_after`` epochs in this call returns ``(None, info)``, for tests). Returns the
    estimator (written atomically to ``out`` if given) and ``info`` (``train_s`` [s], ``simulate_s``, ``hours``)."""
    t0 = time.perf_counter()
    base = base_filter(tuple(cfg.sensors), cfg.lag_s, cfg.seed)
    u, y, v = data if data is not None else training_data(cfg, base.sensors, progress=progress)
    t_sim = time.perf_counter() - t0
    est = NeuralResidualEstimator(
        sensors=tuple(base.sensors),
        lag_s=cfg.lag_s,
        linear=_linear_settings(base),
        channels=cfg.channels,
        n_layers=cfg.n_layers,
        epochs=cfg.epochs,
        batch_size=cfg.batch_size,
        learning_rate=cfg.learning_rate,
        random_state=cfg.seed,
        dt=cfg.dt,
    )
    ckpt = None if out is None else Path(str(out) + ".ckpt")
    warm = None
    if resume:
        if ckpt is None or not ckpt.exists():
            raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}")
        meta, tensors = load_checkpoint(ckpt, kind=CHECKPOINT_KIND, required_meta=("config", "epoch"))
        if meta["config"] != cfg.as_json():
            diff = {
                k: (meta["config"].get(k), x) for k, x in cfg.as_json().items() if meta["config"].get(k) != x
            }
            raise ValueError(f"checkpoint {ckpt} was written for other settings (checkpoint, now): {diff}")
        warm = {
            "net": {k[4:]: t for k, t in tensors.items() if k.startswith("net.")},
            "optimizer": _opt_state(meta, tensors),
            "epoch": meta["epoch"],
            "log_center": tensors["log_center"].numpy(),
            "loss_curve": meta["loss_curve"],
        }
    bar = tqdm(
        total=cfg.epochs,
        initial=0 if warm is None else warm["epoch"],
        desc="train neural",
        unit="epoch",
        disable=not progress,
    )
    ran = [0]

    class _Stop(Exception):
        pass

    def callback(epoch: int, e: NeuralResidualEstimator, opt: torch.optim.Optimizer) -> None:
        bar.update(1)
        bar.set_postfix(loss=f"{e.loss_curve_[-1]:.4f}")
        if ckpt is not None:
            om, ot = _opt_tensors(opt)
            tensors = {f"net.{k}": t.detach().clone() for k, t in e.net_.state_dict().items()}
            tensors.update(ot)
            tensors["log_center"] = torch.from_numpy(np.asarray(e.log_center_, float))
            meta = {"config": cfg.as_json(), "epoch": epoch, "loss_curve": e.loss_curve_, **om}
            save_checkpoint(ckpt, kind=CHECKPOINT_KIND, meta=meta, tensors=tensors)
        ran[0] += 1
        if stop_after is not None and ran[0] >= stop_after and epoch < cfg.epochs:
            raise _Stop

    try:
        est.fit(u, y, v, base=base, callback=callback, warm_start=warm)
    except _Stop:
        bar.close()
        return None, {"epochs_done": (0 if warm is None else warm["epoch"]) + ran[0]}
    bar.close()
    est.training_conditions_ = cfg.conditions()
    info = {
        "train_s": time.perf_counter() - t0,
        "simulate_s": t_sim,
        "hours": u.shape[0] * cfg.record_s / 3600.0,
        "n_records": int(u.shape[0]),
        "epochs": cfg.epochs,
    }
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        est.save(out)
        if ckpt is not None and ckpt.exists():
            ckpt.unlink()
    return est, info


def train_bank(
    cfg: ResidualTrainConfig,
    out: str | os.PathLike[str] | None = None,
    *,
    progress: bool = True,
    data: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[WienerBankEstimator, dict[str, Any]]:
    """Fit the RMS-scheduled linear bank on the same data (one least-squares pass: nothing to checkpoint)."""
    t0 = time.perf_counter()
    base = base_filter(tuple(cfg.sensors), cfg.lag_s, cfg.seed)
    u, y, v = data if data is not None else training_data(cfg, base.sensors, progress=progress)
    est = WienerBankEstimator(
        sensors=tuple(base.sensors),
        lag_s=cfg.lag_s,
        linear=_linear_settings(base),
        n_bins=cfg.n_bins,
        dt=cfg.dt,
    ).fit(u, y, v)
    est.training_conditions_ = cfg.conditions()
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        est.save(out)
    return est, {"train_s": time.perf_counter() - t0, "hours": u.shape[0] * cfg.record_s / 3600.0}
