"""The notebooks in ``notebooks/``: committed without outputs (nbstripout-style), every code cell valid Python and
every import in them resolvable (default tier), and each runs top to bottom in quick mode (``ROAD_ENV_QUICK=1``)
on the ``python3`` kernel (ipykernel), a time limit per cell (slow tier: 15–25 s a notebook)."""

from __future__ import annotations

import ast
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


def _code_cells(path: Path) -> list[tuple[int, str]]:
    """(index, source) of each code cell, IPython magics and shell lines (``%``, ``!``) blanked out."""
    nb = nbformat.read(path, as_version=4)
    cells = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type == "code":
            lines = [
                "" if line.lstrip().startswith(("%", "!")) else line for line in cell.source.splitlines()
            ]
            cells.append((i, "\n".join(lines)))
    return cells


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_cells_compile_and_their_imports_resolve(path):
    """The cheap part of running a notebook: each cell parses, and each ``import`` / ``from … import`` in it
    finds its module and names (what a rename in the packages breaks first)."""
    imports = []
    for i, source in _code_cells(path):
        tree = ast.parse(source, filename=f"{path.name} cell {i}")
        imports += [node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom))]
    assert imports, f"{path.name} imports nothing"
    namespace: dict = {}
    exec(compile(ast.Module(body=imports, type_ignores=[]), f"{path.name} imports", "exec"), namespace)


@pytest.mark.slow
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
