"""P1 — the paper's protocol (``docs/protocols.md``), reproduced faithfully, with the closed-loop score beside it.

One 12.5 s record at 60 km/h, dt 0.01 s (1250 samples); the first 850 samples train, the last 400 test. The NARX
has input and feedback delays 1:2, one logsig hidden layer, a linear output, and is trained with
Levenberg–Marquardt in open loop (series-parallel: the *true* road at t−1, t−2 is fed back), as MATLAB's
``narxnet`` + ``trainlm`` do. It is scored in open loop on the 400 held-out samples (the paper's protocol) and, for
the same trained network and the same samples, in closed loop (its own estimates fed back — what a deployed
estimator can do). The BP baseline is a static MLP on the same tapped inputs, without feedback.

Inputs: the two the paper names (heave and pitch acceleration) and the 7-channel variant (the accelerations of all
seven degrees of freedom, reading section 4's "7 input neurons"). Noise: 0 and 5 % of each channel's RMS (the
paper does not state its level). Every figure is the mean over ``n_seeds`` independent records (the paper used
one), with its standard deviation.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from estimators.models.bp import BPEstimator
from estimators.models.narx import NARXEstimator
from road_env.simulate import SimulationResult

from .datasets import PAPER_7_CHANNELS, simulate_records
from .metrics import max_relative_error, pearson_r, rmse

__all__ = ["METHODS", "PAPER_TABLE3", "P1Record", "run_p1", "simulate_p1"]

PAPER_TABLE3 = {"B": {"R": 0.95690, "rmse_m": 0.0085}, "C": {"R": 0.92380, "rmse_m": 0.0268}}
N_TRAIN, N_TEST = 850, 400
TWO_INPUTS = ("heave_acc", "pitch_acc")
NOISE_LEVELS = (0.0, 0.05)


@dataclass(frozen=True)
class P1Record:
    """One P1 record: the simulation, the inputs for each input set, and the front-left road."""

    sim: SimulationResult
    road_class: str
    noise: float
    seed: int


def simulate_p1(road_class: str, noise: float, seed: int) -> P1Record:
    """The 1250-sample P1 record (all 7 DOF accelerations simulated; input sets pick their columns)."""
    rec = simulate_records(
        np.random.default_rng(seed),
        1,
        sensors=PAPER_7_CHANNELS,
        road_classes=road_class,
        speeds_kmh=60.0,
        noise=noise,
        duration_s=12.5,
        dt=0.01,
    )
    sim = rec.sim
    return P1Record(sim=sim, road_class=road_class, noise=noise, seed=seed)


def _inputs(rec: P1Record, names: Sequence[str]) -> np.ndarray:
    idx = [rec.sim.channel_names.index(n) for n in names]
    return rec.sim.channels[0][:, idx]


def _scores(pred: np.ndarray, y: np.ndarray) -> dict[str, float]:
    p, t = pred[N_TRAIN:], y[N_TRAIN:]  # the 400 held-out samples only
    if not np.isfinite(p).all():
        return {"R": float("nan"), "rmse_m": float("nan"), "max_rel_err": float("nan")}
    return {"R": pearson_r(p, t), "rmse_m": rmse(p, t), "max_rel_err": max_relative_error(p, t)}


METHODS: dict[str, tuple[Sequence[str], Callable[[int, Sequence[str]], object]]] = {
    "NARX": (TWO_INPUTS, lambda seed, s: NARXEstimator(seed=seed, sensors=tuple(s), dt=0.01)),
    "NARX-7ch": (PAPER_7_CHANNELS, lambda seed, s: NARXEstimator(seed=seed, sensors=tuple(s), dt=0.01)),
    "BP": (TWO_INPUTS, lambda seed, s: BPEstimator(seed=seed, sensors=tuple(s), dt=0.01)),
}


def run_p1(
    n_seeds: int = 5, *, classes: Sequence[str] = ("B", "C"), base_seed: int = 2021, progress: bool = False
) -> tuple[list[dict], dict[tuple, P1Record], dict[tuple, dict[str, np.ndarray]]]:
    """Run P1; returns (JSON rows, the first seed's records, the first seed's predictions for figures)."""
    from tqdm.auto import tqdm

    raw: dict[tuple, list[dict[str, float]]] = {}
    records, preds = {}, {}
    jobs = [(c, n, s) for c in classes for n in NOISE_LEVELS for s in range(n_seeds)]
    for road_class, noise, s in tqdm(jobs, desc="P1", disable=not progress):
        rec = simulate_p1(road_class, noise, base_seed + 1000 * s + (ord(road_class) - 65))
        y = rec.sim.road[0, :, 0]
        if s == 0:
            records[(road_class, noise)] = rec
        for method, (names, make) in METHODS.items():
            u = _inputs(rec, names)
            est = make(base_seed + s, names).fit(u[:N_TRAIN], y[:N_TRAIN])
            closed = est.predict(u)
            # BP has no feedback: it never sees the road, so its one score is a closed-loop (deployable) one.
            modes = (
                (("closed_loop", closed),)
                if method == "BP"
                else (("open_loop", est.predict_open_loop(u, y)), ("closed_loop", closed))
            )
            for mode, pred in modes:
                raw.setdefault((method, mode, road_class, noise), []).append(_scores(pred, y))
                if s == 0:
                    preds.setdefault((road_class, noise), {})[f"{method} {mode}"] = pred
    rows = []
    for (method, mode, road_class, noise), scores in raw.items():
        names = METHODS[method][0]
        row = {
            "protocol": "P1",
            "method": method,
            "inputs": ",".join(names),
            "mode": mode,
            "road_class": road_class,
            "noise": noise,
        }
        for key in ("R", "rmse_m", "max_rel_err"):
            vals = np.array([sc[key] for sc in scores])
            row[key] = float(np.nanmean(vals)) if np.isfinite(vals).any() else float("nan")
            row[f"{key}_std"] = float(np.nanstd(vals)) if np.isfinite(vals).any() else float("nan")
        row["n_seeds"] = len(scores)
        row["n_diverged"] = int(sum(not np.isfinite(sc["R"]) for sc in scores))
        row["paper_R"] = PAPER_TABLE3[road_class]["R"] if method == "NARX" and mode == "open_loop" else None
        row["paper_rmse_m"] = PAPER_TABLE3[road_class]["rmse_m"] if row["paper_R"] is not None else None
        rows.append(row)
    return rows, records, preds
