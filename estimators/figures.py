"""Paper-style figures (matplotlib, imported lazily; the ``plot`` extra). Every function writes PNG files into
``out_dir`` and returns their paths."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def _plt() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("figures need matplotlib: pip install 'road-env[plot]'") from exc
    return plt


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    tmp.replace(path)
    _plt().close(fig)
    return path


def p1_figures(records: dict, preds: dict, out_dir: str | Path, n_train: int = 850) -> list[Path]:
    """Road profiles (left/right, front/rear), body heave and pitch accelerations, identified vs true and the
    relative error, per class, with and without noise (the paper's figures 3–18)."""
    plt = _plt()
    out = Path(out_dir)
    paths = []
    for (road_class, noise), rec in sorted(records.items()):
        sim = rec.sim
        t = sim.time
        tag = f"{road_class}_noise{round(noise * 100)}"
        if noise == 0:
            fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
            for ax, (i, j, side) in zip(axes, ((0, 2, "left"), (1, 3, "right")), strict=True):
                ax.plot(t, sim.road[0, :, i] * 1e3, label=f"{side} front")
                ax.plot(t, sim.road[0, :, j] * 1e3, label=f"{side} rear", alpha=0.8)
                ax.set_ylabel("road [mm]")
                ax.legend(loc="upper right")
            axes[0].set_title(f"Road under the wheels, class {road_class}, 60 km/h (rear = front delayed)")
            axes[1].set_xlabel("time [s]")
            paths.append(_save(fig, out / f"p1_road_{road_class}.png"))
        fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
        for ax, name, unit in zip(axes, ("heave_acc", "pitch_acc"), ("m/s²", "rad/s²"), strict=True):
            ax.plot(t, sim.channels[0, :, sim.channel_names.index(name)], lw=0.8)
            ax.set_ylabel(f"{name} [{unit}]")
        axes[0].set_title(f"Body accelerations, class {road_class}, noise {noise:.0%}")
        axes[1].set_xlabel("time [s]")
        paths.append(_save(fig, out / f"p1_acc_{tag}.png"))

        y = sim.road[0, :, 0]
        tt = t[n_train:]
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        axes[0].plot(tt, y[n_train:] * 1e3, "k", lw=1.5, label="true (front left)")
        for key, style in (("NARX open_loop", "-"), ("NARX closed_loop", "--"), ("BP closed_loop", ":")):
            p = preds[(road_class, noise)][key]
            axes[0].plot(tt, p[n_train:] * 1e3, style, lw=1, label=key.replace("_", "-"))
            err = (p[n_train:] - y[n_train:]) / np.abs(y[n_train:]).max()
            axes[1].plot(tt, err * 100, style, lw=1, label=key.replace("_", "-"))
        axes[0].set_ylabel("road [mm]")
        axes[0].set_title(
            f"Identified vs true on the 400 held-out samples, class {road_class}, noise {noise:.0%}"
        )
        axes[0].legend(loc="upper right", fontsize=8)
        axes[1].set_ylabel("error / max|true| [%]")
        axes[1].set_xlabel("time [s]")
        paths.append(_save(fig, out / f"p1_identified_{tag}.png"))
    return paths
