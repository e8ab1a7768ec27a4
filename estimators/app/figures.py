"""Paper-style figures (matplotlib, imported lazily; the ``plot`` extra). Every function writes its files
atomically (in the format of the file's extension: :data:`FORMATS`) and returns their paths; with ``batch`` (a
:class:`road_env.atomic.OutputBatch`) they appear only when the batch commits."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from road_env.atomic import OutputBatch, staged_path

#: File types a figure can be written as (by the output's extension).
FORMATS = (".png", ".pdf", ".svg")


def _plt() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("figures need matplotlib: pip install 'road-env[plot]'") from exc
    return plt


def _save(fig: Any, path: Path, batch: OutputBatch | None = None) -> Path:
    suffix = path.suffix.lower() or ".png"
    if suffix not in FORMATS:
        raise ValueError(f"{path}: figures are written as {list(FORMATS)}, not {path.suffix!r}")
    try:
        with staged_path(path, batch, suffix=suffix) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight", format=suffix[1:])
    finally:
        _plt().close(fig)
    return path


def p1_figures(
    records: dict, preds: dict, out_dir: str | Path, n_train: int = 850, batch: OutputBatch | None = None
) -> list[Path]:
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
            paths.append(_save(fig, out / f"p1_road_{road_class}.png", batch))
        fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
        for ax, name, unit in zip(axes, ("heave_acc", "pitch_acc"), ("m/s²", "rad/s²"), strict=True):
            ax.plot(t, sim.channels[0, :, sim.channel_names.index(name)], lw=0.8)
            ax.set_ylabel(f"{name} [{unit}]")
        axes[0].set_title(f"Body accelerations, class {road_class}, noise {noise:.0%}")
        axes[1].set_xlabel("time [s]")
        paths.append(_save(fig, out / f"p1_acc_{tag}.png", batch))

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
        paths.append(_save(fig, out / f"p1_identified_{tag}.png", batch))
    return paths


# ------------------------------------------------------------------------------------- PSD against ISO 8608
_BAND_COLOURS = ("#e8f3e8", "#f7f7e0")


def _draw_psd(ax: Any, elevation: Any, dx: float, band: tuple[float, float] | None, label: str) -> dict:
    """Welch PSD of ``elevation`` on log-log axes over the ISO 8608 class bands A–H (shaded and labelled),
    with the Gd(n0) line fitted (w = 2) over ``band``. Returns the fit: class, Gd(n0), band."""
    from road_env.road import DEFAULT_BAND, ISO_CLASSES, N0, class_bounds, classify, estimate_psd, fit_gd_n0

    band = tuple(DEFAULT_BAND if band is None else band)
    e = np.asarray(elevation, dtype=np.float64).ravel()
    e = e[np.isfinite(e)]
    n, G = estimate_psd(e, dx)
    gd = fit_gd_n0(n, G, band)
    keep = (n > 0) & (n < n[-1])  # no zero frequency on log axes; the Nyquist bin holds half a bin's power
    n, G = n[keep], G[keep]
    lo_n, hi_n = max(n[0], 1e-3), n[-1]
    grid = np.geomspace(lo_n, hi_n, 200)
    shape = (grid / N0) ** -2.0
    for i, cls in enumerate(ISO_CLASSES):
        lo, hi = class_bounds(cls)
        ax.fill_between(grid, lo * shape, hi * shape, color=_BAND_COLOURS[i % 2], lw=0, zorder=0)
        ax.plot(grid, hi * shape, color="0.75", lw=0.5, zorder=1)
        # Label each band at the left-hand edge (the estimate's PSD usually lies lower there).
        x_lab = lo_n * 1.12
        ax.text(
            x_lab,
            np.sqrt(lo * hi) * (x_lab / N0) ** -2.0,
            cls,
            fontsize=8,
            ha="left",
            va="center",
            color="0.3",
            zorder=2,
        )
    ax.loglog(n, G, lw=1.0, color="C0", label=label, zorder=3)
    fit_n = np.geomspace(band[0], min(band[1], hi_n), 50)
    cls = classify(gd)
    ax.loglog(
        fit_n,
        gd * (fit_n / N0) ** -2.0,
        "--",
        color="C3",
        lw=1.5,
        zorder=4,
        label=f"fit over {band[0]:.3g}–{band[1]:.3g} cycles/m: Gd(n0) = {gd * 1e6:.4g}e-6 m³ (class {cls})",
    )
    ax.axvspan(band[0], min(band[1], hi_n), color="C3", alpha=0.05, zorder=0)
    ax.set_xlim(lo_n, hi_n)
    ax.set_ylim(class_bounds("A")[0] * (hi_n / N0) ** -2.0 / 3.0, class_bounds("H")[1] * (lo_n / N0) ** -2.0)
    ax.set_xlabel("spatial frequency n [cycles/m]")
    ax.set_ylabel("Gd(n) [m³]")
    ax.legend(loc="lower left", fontsize=8)
    return {"iso_class": cls, "gd_n0": gd, "band": band}


def psd_figure(
    elevation: Any,
    dx: float,
    out_path: str | Path,
    *,
    band: tuple[float, float] | None = None,
    label: str = "profile",
    title: str | None = None,
    batch: OutputBatch | None = None,
) -> Path:
    """Welch PSD of a road profile or an estimate (NaNs dropped) against the ISO 8608 class bands A–H.

    Parameters
    ----------
    elevation
        Elevation [m] sampled every ``dx`` [m] (leading/trailing NaNs, e.g. an estimator's lag, are dropped).
    dx
        Sample spacing [m] (``speed * dt`` for a constant-speed record).
    out_path
        File to write (atomically), ``.png``, ``.pdf`` or ``.svg``.
    band
        Spatial band [cycles/m] of the Gd(n0) fit (w = 2); default ``road_env.road.DEFAULT_BAND``.
    label, title
        Legend label of the PSD and figure title.
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    fit = _draw_psd(ax, elevation, dx, band, label)
    ax.set_title(title or f"Displacement PSD and ISO 8608 classes (fit: class {fit['iso_class']})")
    return _save(fig, Path(out_path), batch)


def estimate_figure(
    distance: Any,
    estimate: Any,
    profile: Any,
    dx: float,
    out_path: str | Path,
    *,
    band: tuple[float, float] | None = None,
    title: str | None = None,
    batch: OutputBatch | None = None,
) -> Path:
    """Two panels: the estimated road over distance [mm], and its PSD against the ISO 8608 class bands.

    ``distance`` and ``estimate`` share one axis (NaNs in the estimate are left as gaps); the PSD is that of
    ``profile``, the estimate on a uniform distance grid of spacing ``dx`` [m] (for a constant speed, the
    estimate itself; the caller resamples a varying-speed estimate and drops any warm-up).
    """
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 8), gridspec_kw={"height_ratios": [1, 1.4]})
    d = np.asarray(distance, dtype=np.float64)
    e = np.asarray(estimate, dtype=np.float64)
    axes[0].plot(d, e * 1e3, lw=0.7)
    axes[0].set_xlabel("distance [m]")
    axes[0].set_ylabel("estimated road [mm]")
    axes[0].set_title(title or "Estimated front-left road")
    fit = _draw_psd(axes[1], profile, dx, band, "estimate")
    axes[1].set_title(f"PSD of the estimate (class {fit['iso_class']})")
    fig.tight_layout()
    return _save(fig, Path(out_path), batch)


def evaluate_figures(
    rows: list[dict[str, Any]], out: str | Path, batch: OutputBatch | None = None
) -> list[Path]:
    """R against lag and against speed (linear car, class B, 5 % noise), with both bounds; PNGs in ``out``."""
    plt = _plt()
    out = Path(out)
    paths = []
    p2 = [
        r
        for r in rows
        if r["protocol"] == "P2"
        and r["noise"] == 0.05
        and r["road_class"] in ("B",)
        and r.get("car", "linear") == "linear"
    ]
    for sensors in sorted({r["sensors"] for r in p2}):
        sub = [r for r in p2 if r["sensors"] == sensors]
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        at60 = [r for r in sub if r["speed_kmh"] == 60.0]
        for m in sorted({r["method"] for r in at60}):
            pts = sorted((r["lag_s"], r["R_band"]) for r in at60 if r["method"] == m)
            axes[0].plot(*zip(*pts, strict=True), "o-", label=m)
        if at60:
            axes[0].axhline(at60[0]["R_bound_band"], color="k", ls="--", label="non-causal bound")
        axes[0].set(xlabel="lag [s]", ylabel="R (causal 30 m band)", title=f"{sensors}, 60 km/h, B, 5 %")
        axes[0].legend(fontsize=7)
        lag05 = [r for r in sub if r["lag_s"] == 0.5]
        for m in sorted({r["method"] for r in lag05}):
            pts = sorted((r["speed_kmh"], r["R_band"]) for r in lag05 if r["method"] == m)
            axes[1].plot(*zip(*pts, strict=True), "o-", label=m)
        bpts = sorted({(r["speed_kmh"], r["R_bound_band"]) for r in lag05})
        if bpts:
            axes[1].plot(*zip(*bpts, strict=True), "k--", label="non-causal bound")
        axes[1].set(xlabel="speed [km/h]", ylabel="R (causal 30 m band)", title="lag 0.5 s")
        axes[1].legend(fontsize=7)
        fig.tight_layout()
        paths.append(_save(fig, out / f"p2_{sensors.replace(',', '-')}.png", batch))
    return paths
