"""The module import graph of road_env, estimators and agents: no circle inside a package, and dependencies
that point one way (road_env <- estimators <- agents).

The graph is read with :mod:`ast` from every ``.py`` file, with the imports at module level *and* inside
functions (a lazy import is still a dependency), relative imports resolved. ``from a.b import c`` is an edge to
the module ``a.b.c`` where that module exists, else to ``a.b`` (as grimp / import-linter count it); importing a
submodule is not counted as importing its parent package's ``__init__``. Imports under ``if TYPE_CHECKING:``
count too: two modules that name each other's types cannot be read one without the other.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("road_env", "estimators", "agents")

Graph = Mapping[str, set[str]]


def module_names(root: Path, packages: Iterable[str]) -> dict[str, Path]:
    """``{dotted module name: file}`` of every ``.py`` file under ``root/<package>`` (``__init__`` -> the package)."""
    out = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _resolve(name: str, known: Mapping[str, Path]) -> str | None:
    """``name`` if it is a known module, else its longest known prefix, else None (a module outside the scan)."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in known:
            return candidate
    return None


def imports_of(module: str, path: Path, known: Mapping[str, Path]) -> set[str]:
    """The known modules that ``module`` (file ``path``) imports anywhere in its source."""
    is_package = path.name == "__init__.py"
    package = module if is_package else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                if node.level > 1:
                    base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(p for p in [*base_parts, node.module or ""] if p)
            else:
                base = node.module or ""
            targets = [f"{base}.{alias.name}" for alias in node.names]  # a submodule, or a name in `base`
        else:
            continue
        for target in targets:
            resolved = _resolve(target, known)
            if resolved is not None and resolved != module:
                out.add(resolved)
    return out


def import_graph(root: Path = ROOT, packages: Iterable[str] = PACKAGES) -> dict[str, set[str]]:
    """``{module: modules it imports}`` over ``packages`` under ``root``."""
    known = module_names(root, packages)
    return {m: imports_of(m, p, known) for m, p in known.items()}


def collapse(graph: Graph, scope: str, merged: Iterable[str] = ()) -> dict[str, set[str]]:
    """The graph among the modules of package ``scope``, each package in ``merged`` drawn as one node."""

    def node(m: str) -> str | None:
        for sub in merged:
            if m == sub or m.startswith(sub + "."):
                return sub
        return m if m == scope or m.startswith(scope + ".") else None

    out: dict[str, set[str]] = {}
    for m, targets in graph.items():
        a = node(m)
        if a is None:
            continue
        out.setdefault(a, set())
        for t in targets:
            b = node(t)
            if b is not None and b != a:
                out[a].add(b)
    return out


def find_cycle(graph: Graph) -> list[str] | None:
    """One import circle of ``graph`` as ``[m0, m1, ..., m0]``, or None when it has none."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                return [*path[path.index(t) :], t]
            if t not in state:
                found = visit(t)
                if found:
                    return found
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def assert_no_cycle(graph: Graph, what: str) -> None:
    cycle = find_cycle(graph)
    assert cycle is None, f"import circle in {what}: " + " -> ".join(cycle or [])


# ---- the checker can fail ---------------------------------------------------------------------------------


def test_find_cycle_reports_a_circle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set(), "d": {"a", "c"}}) is None
    with pytest.raises(AssertionError, match=r"import circle in toy: a -> b -> a"):
        assert_no_cycle({"a": {"b"}, "b": {"a"}}, "toy")


def test_graph_sees_function_level_and_relative_imports(tmp_path: Path) -> None:
    pkg = tmp_path / "toy"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "model.py").write_text("def stepper():\n    from .sub.step import Stepper\n    return Stepper\n")
    (pkg / "sub" / "step.py").write_text("from ..model import helper\nimport os\n")
    (pkg / "free.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from toy import model\n"
    )
    graph = import_graph(tmp_path, ["toy"])
    assert graph["toy.model"] == {"toy.sub.step"}
    assert graph["toy.sub.step"] == {"toy.model"}
    assert graph["toy.free"] == {"toy.model"}
    assert find_cycle(graph) == ["toy.model", "toy.sub.step", "toy.model"]
    # merged into one node, the circle inside toy.sub... is still seen across the boundary
    assert find_cycle(collapse(graph, "toy", ["toy.sub"])) == ["toy.model", "toy.sub", "toy.model"]


# ---- the project -------------------------------------------------------------------------------------------

GRAPH = import_graph()

SCOPES = [
    pytest.param("road_env", ("road_env.envs",), id="road_env"),
    pytest.param("road_env.envs", (), id="road_env.envs"),
    pytest.param("estimators", (), id="estimators"),
    pytest.param("agents", (), id="agents"),
]


@pytest.mark.parametrize(("scope", "merged"), SCOPES)
def test_no_import_circle(scope: str, merged: tuple[str, ...]) -> None:
    """No circle among the modules of ``scope`` (a package in ``merged`` counts as one module: its own
    circles are the business of its own case)."""
    sub = collapse(GRAPH, scope, merged)
    assert len(sub) > 3, f"no modules found for {scope}"
    assert_no_cycle(sub, scope)


@pytest.mark.parametrize(
    ("package", "forbidden"), [("road_env", ("estimators", "agents")), ("estimators", ("agents",))]
)
def test_dependencies_point_one_way(package: str, forbidden: tuple[str, ...]) -> None:
    """road_env <- estimators <- agents: a package imports nothing of the packages that build on it."""
    bad = sorted(
        f"{m} -> {t}"
        for m, targets in GRAPH.items()
        if m.split(".")[0] == package
        for t in targets
        if t.split(".")[0] in forbidden
    )
    assert not bad, f"{package} imports {', '.join(forbidden)}: " + "; ".join(bad)
