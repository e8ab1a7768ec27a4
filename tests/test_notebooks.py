"""The notebooks in ``notebooks/``: committed without outputs (nbstripout-style), and each runs top to bottom in
quick mode (``ROAD_ENV_QUICK=1``) on the ``python3`` kernel (ipykernel), a time limit per cell."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="notebooks need the 'notebooks' extra")
nbclient = pytest.importorskip("nbclient", reason="notebooks need the 'notebooks' extra")
pytest.importorskip("ipykernel", reason="notebooks need the 'notebooks' extra")

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
CELL_TIMEOUT_S = 120


def test_there_are_notebooks():
    assert [p.name for p in NOTEBOOKS] == [
        "01_reproduce_paper.ipynb",
        "02_estimate_from_csv.ipynb",
        "03_rl_downstream.ipynb",
        "04_speed_advisory.ipynb",
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            assert cell.outputs == [], f"{path.name} cell {i} has outputs; strip them (nbstripout)"
            assert cell.execution_count is None, f"{path.name} cell {i} has an execution count"
    assert "widgets" not in nb.metadata


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_in_quick_mode(path, tmp_path, monkeypatch):
    # The kernel inherits this environment: quick sizes, this interpreter first on PATH (the python3 kernel
    # spec runs plain `python`), no GUI backend.
    monkeypatch.setenv("ROAD_ENV_QUICK", "1")
    monkeypatch.setenv("PATH", os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    assert list(tmp_path.iterdir()) == [], "notebooks must not write into their working directory"
