"""Repository-wide pytest hooks (the test fixtures are in ``tests/conftest.py``).

Doctests: ``--doctest-modules`` (``pyproject.toml``) would import every module of ``road_env``, ``estimators``
and ``agents`` at collection to look for examples. Only the modules whose source holds a ``>>>`` prompt are
collected, so collection imports what has doctests and nothing else. ``tests/`` is collected as usual.
"""

from __future__ import annotations

from pathlib import Path

PACKAGES = ("road_env", "estimators", "agents")
ROOT = Path(__file__).resolve().parent


def _in_a_package(path: Path) -> bool:
    try:
        rel = path.resolve().relative_to(ROOT)
    except ValueError:
        return False
    return rel.parts[:1] in {(p,) for p in PACKAGES}


def pytest_ignore_collect(collection_path: Path, config) -> bool | None:
    """Skip a package module without a ``>>>`` in its source (it has no doctest to run)."""
    if collection_path.suffix != ".py" or not _in_a_package(collection_path):
        return None
    try:
        text = collection_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None  # let pytest report it
    return True if ">>>" not in text else None
