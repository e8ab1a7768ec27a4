"""Road generation speed: ``road_env.road.generate_road`` against PyPI ``roadprofile``, same length and dx.

Run: ``python benchmarks/bench_road.py`` or ``road-env bench``. Target: ``roadgen_vs_roadprofile`` >= 1000
(how many times faster ours is) at the default 1000 m, dx = 0.05 m.

Both are timed in this process with ``time.perf_counter``, best of several repeats (ours after a warm-up call;
roadprofile is plain NumPy in a Python loop, seconds per call, and needs none).
``roadprofile.RoadProfile.generate`` sums ``L/(2·dx)`` cosines at every sample in a Python loop (O(N²)); ours
is one ``irfft`` (O(N log N)) and does more work: two correlated tracks (left/right coherence), Gaussian
coefficients, validation and a frozen ``RoadProfile``. The ratio grows with the length (about 100× at 100 m,
1500× at 500 m, dx = 0.05 m). Ours is cheap, so it gets ten times the repeats (a best-of estimate only gets
tighter with more repeats, never smaller than the true cost).

``roadprofile`` is the optional extra ``bench`` (``pip install 'road-env[bench]'``); it is imported lazily.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from road_env.road import GD_N0, generate_road

_MISSING = "roadprofile is not installed: pip install 'road-env[bench]' (or pip install roadprofile)"


def _best_time(fn: Callable[[], Any], repeat: int, warm_up: bool = True) -> float:
    if warm_up:
        fn()  # imports, FFT plans, caches
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_roadgen_vs_roadprofile(
    length_m: float = 1000.0, dx: float = 0.05, repeat: int = 3, road_class: str = "B"
) -> dict[str, float]:
    """Time one road of ``length_m`` [m] at spacing ``dx`` [m] from each generator.

    Returns
    -------
    dict
        ``ours_s`` and ``roadprofile_s`` (best wall time [s]) and ``roadgen_vs_roadprofile`` =
        ``roadprofile_s / ours_s``.

    Raises
    ------
    ModuleNotFoundError
        If ``roadprofile`` is not installed (with the install command in the message).
    """
    try:
        import roadprofile
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(_MISSING) from exc

    rng = np.random.default_rng(0)
    # roadprofile's class table holds the upper class bounds (B = 128e-6); give it our Gd(n0) so both make the
    # same road roughness (the timing does not depend on it).
    theirs = roadprofile.RoadProfile(Gdn0=GD_N0[road_class])
    ours_s = _best_time(lambda: generate_road(road_class, length_m, rng, dx=dx), 10 * repeat)
    theirs_s = _best_time(lambda: theirs.generate(L=length_m, dx=dx), repeat, warm_up=False)
    return {"ours_s": ours_s, "roadprofile_s": theirs_s, "roadgen_vs_roadprofile": theirs_s / ours_s}


def run(quick: bool = False) -> dict[str, Any]:
    """Figures for ``road-env bench`` (``quick``: 500 m, one repeat of roadprofile)."""
    try:
        res = bench_roadgen_vs_roadprofile(length_m=500.0 if quick else 1000.0, repeat=1 if quick else 3)
    except ModuleNotFoundError as exc:
        return {"roadgen_vs_roadprofile": f"skipped ({exc})"}
    # road-specific keys: `road-env bench` merges the figures of every benchmark into one table
    return {
        "roadgen_s": res["ours_s"],
        "roadprofile_s": res["roadprofile_s"],
        "roadgen_vs_roadprofile": res["roadgen_vs_roadprofile"],
    }


if __name__ == "__main__":
    try:
        figures = bench_roadgen_vs_roadprofile()
    except ModuleNotFoundError as err:
        raise SystemExit(str(err)) from None
    for key, value in figures.items():
        print(f"{key}: {value:.4g}")
