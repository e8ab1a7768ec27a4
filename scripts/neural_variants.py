"""Issue 13 follow-up: variants of the neural residual, measured on the held-out grid of ``docs/neural.md``.

Not part of the package: an experiment script. It simulates the shipped neural estimator's training records once
(:func:`estimators.training.residual.training_data`, the default :class:`ResidualTrainConfig`, 1 h per car) and
the held-out records of ``road-env evaluate --cars CAR --speeds 60,100 --noises 0.05 --sensor-set S`` (the same
test streams: tag ``2 · class_index + speed_index + 1``, 3 records of 60 s), caches both under ``--cache``, then
trains one variant at a time and prints the causal band R per class, speed and car next to the shipped kinds:

* ``bank_base``: the residual on top of the bank's blended output instead of the global linear filter;
* ``bank_gate``: the same, the residual multiplied by ``Σ softplus(a_i) · |shape_i|`` (the running skewness and
  excess kurtosis features: zero for a linear car on a Gaussian road);
* ``gate_mix``: the global filter plus ``g · (bank − global + s_w · r)``, ``g`` a bounded gate on the shape
  features (:class:`GatedMixResidual`: exactly the global filter where the car looks linear);
* ``bank_base_e40``: ``bank_base`` with 40 epochs.

Usage::

    PYTHONPATH=. python scripts/neural_variants.py --variants bank_base,bank_gate --json /tmp/nv/out.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from estimators.defaults import default_estimator
from estimators.evaluation.datasets import chunk_seed, simulate_records
from estimators.evaluation.metrics import score_record
from estimators.evaluation.selection import held_out_mix
from estimators.models.neural_residual import NeuralResidualEstimator
from estimators.models.tcn import ResidualTCN
from estimators.models.wiener_bank import WienerBankEstimator
from estimators.training.residual import (
    ResidualTrainConfig,
    _linear_settings,
    base_filter,
    train_bank,
    training_data,
)

CLASSES = ("A", "B", "C", "D", "E")
SPEEDS = (60.0, 100.0)
CARS = ("linear", "nonlinear")


class BankBaseResidual(NeuralResidualEstimator):
    """The neural residual on top of a fitted bank (``bank_``) instead of the global linear filter."""

    bank_: WienerBankEstimator
    gated: bool = False

    def _linear_stream(self, u: np.ndarray) -> np.ndarray:
        return self.bank_.stream_batch(u)

    def _new_net(self) -> ResidualTCN:
        torch.manual_seed(int(self.random_state))
        n_acc = len(self._acc_cols)
        shape = list(range(2 * (n_acc + 1), 2 * (n_acc + 1) + 2 * n_acc))
        cls = GatedTCN if self.gated else ResidualTCN
        args = (self._n_features(), int(self.channels), int(self.n_layers), int(self.kernel_size))
        return GatedTCN(*args, shape_idx=shape) if cls is GatedTCN else ResidualTCN(*args)


class GatedTCN(ResidualTCN):
    """TCN residual times a non-negative gate that is zero where the shape features are zero."""

    def __init__(self, n_features, channels, n_layers, kernel_size, shape_idx) -> None:
        super().__init__(n_features, channels, n_layers, kernel_size)
        self.shape_idx = list(shape_idx)
        self.gate = nn.Parameter(torch.zeros(len(self.shape_idx)))

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        g = (nn.functional.softplus(self.gate)[None, :, None] * f[:, self.shape_idx].abs()).sum(1)
        return super().forward(f) * g


class GatedMixResidual(BankBaseResidual):
    """The global linear filter plus a gated blend towards the bank and a residual::

        ŷ = w + g · (b − w + s_w · r),    g = tanh(Σ softplus(a_i) · |shape_i|) ∈ [0, 1)

    ``g`` is zero where the running skewness / kurtosis features are zero (a linear car on a Gaussian road: the
    estimate is then exactly the global filter); ``(b − w) / s_w`` is the network's last feature."""

    def _linear_stream(self, u: np.ndarray) -> np.ndarray:
        return self.linear_.stream_batch(u)

    def _n_features(self) -> int:
        return super()._n_features() + 1

    def _features(self, u, w):
        f, s_w, logs = super()._features(u, w)
        d = np.clip((self.bank_.stream_batch(u) - w) / s_w, -8.0, 8.0)
        return np.concatenate([f, d[:, None]], axis=1), s_w, logs

    def _new_net(self) -> ResidualTCN:
        torch.manual_seed(int(self.random_state))
        n_acc = len(self._acc_cols)
        shape = list(range(2 * (n_acc + 1), 2 * (n_acc + 1) + 2 * n_acc))
        return MixTCN(
            self._n_features(), int(self.channels), int(self.n_layers), int(self.kernel_size), shape
        )


class MixTCN(GatedTCN):
    """``g · (d + r)`` with ``d`` the last feature and ``g`` the bounded gate of :class:`GatedMixResidual`."""

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        g = torch.tanh((nn.functional.softplus(self.gate)[None, :, None] * f[:, self.shape_idx].abs()).sum(1))
        return g * (f[:, -1] + ResidualTCN.forward(self, f))


def held_out(sensors, cache: Path):
    path = cache / f"eval_{'-'.join(sensors)}.npz"
    if path.exists():
        return dict(np.load(path))
    out = {}
    for car in CARS:
        for ci, cls in enumerate(CLASSES):
            if cls == "A":
                continue
            for vi, v in enumerate(SPEEDS):
                tag = 2 * ci + vi + 1  # road-env evaluate's tag with --speeds 60,100 --noises 0.05, one set
                rec = simulate_records(
                    np.random.default_rng(chunk_seed(0, "test", tag)),
                    3,
                    sensors=sensors,
                    road_classes=cls,
                    speeds_kmh=v,
                    noise=0.05,
                    duration_s=60.0,
                    dt=0.01,
                    vehicle="nonlinear" if car == "nonlinear" else None,
                )
                out[f"{car}_{cls}_{int(v)}_u"], out[f"{car}_{cls}_{int(v)}_y"] = rec.u, rec.y
    np.savez(path, **out)
    return out


def score(est, ev) -> dict[str, float]:
    res = {}
    for car in CARS:
        for cls in CLASSES[1:]:
            for v in SPEEDS:
                k = f"{car}_{cls}_{int(v)}"
                pred = est.predict_batch(ev[k + "_u"])
                r = [
                    score_record(p, y, dt=0.01, speed=v / 3.6, causal=True)["r_band"]
                    for p, y in zip(pred, ev[k + "_y"], strict=True)
                ]
                res[k] = float(np.mean(r))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sensors", default="heave_acc,roll_acc,pitch_acc")
    ap.add_argument("--variants", default="bank_base,bank_gate")
    ap.add_argument("--cache", default="/tmp/nv")
    ap.add_argument("--json", default="/tmp/nv/out.json")
    ap.add_argument(
        "--mix", action="store_true", help="also score on road-env measure-defaults' held-out mix"
    )
    ap.add_argument("--hours-nonlinear", type=float, default=1.0, help="nonlinear-car training hours [h]")
    a = ap.parse_args()
    sensors = tuple(a.sensors.split(","))
    cache = Path(a.cache)
    cache.mkdir(parents=True, exist_ok=True)
    cfg = ResidualTrainConfig(sensors=sensors, hours_nonlinear=a.hours_nonlinear)
    more = a.hours_nonlinear != 1.0
    tag = f"_nl{a.hours_nonlinear:g}" if more else ""
    tpath = cache / f"train_{'-'.join(sensors)}{tag}.npz"
    t0 = time.perf_counter()
    if not tpath.exists():
        u, y, v = training_data(cfg, sensors, progress=False)
        np.savez(tpath, u=u, y=y, v=v)
    d = np.load(tpath)
    u, y, v = d["u"], d["y"], d["v"]
    print(f"training data {u.shape} in {time.perf_counter() - t0:.0f} s", flush=True)
    ev = held_out(sensors, cache)
    print(f"held-out records ready at {time.perf_counter() - t0:.0f} s", flush=True)
    out = json.loads(Path(a.json).read_text()) if Path(a.json).exists() else {}
    for kind in ("wiener", "bank", "neural"):
        if kind not in out:
            out[kind] = {"scores": score(default_estimator(sensors, 0.0, kind=kind), ev)}
        if a.mix and "mix" not in out[kind]:
            out[kind]["mix"] = held_out_mix(default_estimator(sensors, 0.0, kind=kind))
    bank = default_estimator(sensors, 0.0, kind="bank")
    base = base_filter(sensors, 0.0)
    if more:  # the bank refitted on the same (larger) data, as the shipped one was on the shipped data
        bank = train_bank(cfg, data=(u, y, v), progress=False)[0]
        out["bank" + tag] = {"scores": score(bank, ev)}
        if a.mix:
            out["bank" + tag]["mix"] = held_out_mix(bank)
    for name in a.variants.split(","):
        t1 = time.perf_counter()
        est = (GatedMixResidual if name.startswith("gate_mix") else BankBaseResidual)(
            sensors=sensors,
            lag_s=0.0,
            linear=_linear_settings(base),
            channels=cfg.channels,
            n_layers=cfg.n_layers,
            epochs=40 if name.endswith("e40") else cfg.epochs,
            batch_size=cfg.batch_size,
            learning_rate=cfg.learning_rate,
            random_state=cfg.seed,
        )
        est.bank_, est.gated = bank, name.startswith("bank_gate")
        est.fit(u, y, v, base=base)
        out[name + tag] = {
            "scores": score(est, ev),
            "loss_curve": est.loss_curve_,
            "train_s": time.perf_counter() - t1,
        }
        if a.mix:
            out[name + tag]["mix"] = held_out_mix(est)
        print(name + tag, json.dumps(out[name + tag]), flush=True)
        Path(a.json).write_text(json.dumps(out, indent=1))
    Path(a.json).write_text(json.dumps(out, indent=1))
    kinds = list(out)
    print("car class km/h " + " ".join(kinds))
    for k in out["wiener"]["scores"]:
        print(k, " ".join(f"{out[n]['scores'][k]:.3f}" for n in kinds))


if __name__ == "__main__":
    main()
