"""Fixtures shared by the whole suite.

- ``run_cli``: the ``road-env`` command line run in this process (``road_env.cli.main``, the console script's own
  code path), answering what a subprocess would (exit code, stdout, stderr), without a new interpreter's start-up.
- ``road_env_script``: the installed ``road-env`` console script, for the few subprocess smoke tests that prove
  the entry point itself works.
- ``arx_model_path`` / ``wiener_model_path``: small estimators fitted once per session and saved as model files,
  for the tests that need *a* trained model rather than a particular one.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

SENSORS = ("heave_acc", "pitch_acc")


def _exit_code(exc: SystemExit, stderr) -> int:
    """The exit status Python gives ``SystemExit(code)``: None → 0, an int as is, anything else printed → 1."""
    if exc.code is None:
        return 0
    if isinstance(exc.code, int):
        return exc.code
    print(exc.code, file=stderr)
    return 1


@pytest.fixture
def run_cli(capsys) -> Callable[..., subprocess.CompletedProcess]:
    """``run_cli(*args)`` runs ``road-env ARGS`` in this process and returns a ``CompletedProcess``."""
    from road_env.cli import main

    def run(*args: str) -> subprocess.CompletedProcess:
        capsys.readouterr()  # drop what the test printed before
        try:
            rc = main([str(a) for a in args])
        except SystemExit as exc:  # argparse errors and --help
            rc = _exit_code(exc, sys.stderr)
        captured = capsys.readouterr()
        return subprocess.CompletedProcess(list(args), int(rc or 0), captured.out, captured.err)

    return run


@pytest.fixture(scope="session")
def road_env_script() -> Callable[..., subprocess.CompletedProcess]:
    """``road_env_script(*args, timeout=...)`` runs the installed ``road-env`` console script in a subprocess."""
    found = Path(sys.executable).with_name("road-env")
    script = str(found) if found.exists() else shutil.which("road-env")
    if script is None:
        pytest.fail("the road-env console script is not installed next to this Python (pip install -e .)")

    def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
        cmd = [script, *map(str, args)]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)

    return run


@pytest.fixture(scope="session")
def arx_model_path(tmp_path_factory) -> Path:
    """A linear ARX estimator (60 input taps, lag 0.5 s) fitted on 8 simulated 60 s records, classes B–E,
    40–80 km/h, saved as a model file; fitting takes about a second."""
    from estimators import ARXEstimator
    from road_env.simulate import simulate

    sim = simulate(
        "full",
        road_class=("B", "C", "D", "C", "B", "D", "C", "E"),
        speed_kmh=(40, 50, 60, 70, 80, 60, 55, 65),
        duration_s=60.0,
        channels=SENSORS,
        n_records=8,
        seed=11,
    )
    est = ARXEstimator(
        input_delays=tuple(range(60)), feedback_delays=(1, 2), sensors=SENSORS, dt=0.01, lag_s=0.5, ridge=1e-8
    ).fit(list(sim.channels), list(sim.road[:, :, 0]))
    return est.save(tmp_path_factory.mktemp("model") / "arx.pt")


@pytest.fixture(scope="session")
def wiener_model_path(tmp_path_factory) -> Path:
    """A Wiener estimator (lag 0.1 s, 1 s window) fitted on two simulated 30 s class-C records at 60 km/h."""
    from estimators import WienerEstimator
    from road_env.simulate import simulate

    sim = simulate(
        "full", channels=SENSORS, road_class="C", speed_kmh=60.0, duration_s=30.0, n_records=2, seed=3
    )
    est = WienerEstimator(SENSORS, lag_s=0.1, window_s=1.0).fit(
        sim.channels, sim.road[..., 0], speed=60 / 3.6
    )
    return est.save(tmp_path_factory.mktemp("model") / "wiener.pt")
