"""road_env's modules import each other one way: no circle, counting imports inside functions and type-only ones."""

from __future__ import annotations

import ast
from pathlib import Path

import road_env

ROOT = Path(road_env.__file__).parent.parent
#: Modules another change restructures (``road_env.parallel`` ↔ ``parallel_memo``); the graph skips them.
SKIP = ("road_env.parallel",)


def _imports() -> dict[str, set[str]]:
    files = {}
    for f in (ROOT / "road_env").rglob("*.py"):
        name = ".".join(f.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        if not name.startswith(SKIP):
            files[name] = f
    graph: dict[str, set[str]] = {m: set() for m in files}
    for m, f in files.items():
        package = m if f.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = package
                if node.level:
                    base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                    mod = base + ("." + node.module if node.module else "")
                else:
                    mod = node.module or ""
                targets = [mod, *(f"{mod}.{a.name}" for a in node.names)]
            else:
                continue
            graph[m].update(t for t in targets if t in files and t != m)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (a path that comes back to its start), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(v: str) -> list[str] | None:
        state[v] = 1
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                return [*stack[stack.index(w) :], w]
            if w not in state and (found := visit(w)):
                return found
        stack.pop()
        state[v] = 2
        return None

    for v in sorted(graph):
        if v not in state and (found := visit(v)):
            return found
    return None


def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_road_env_has_no_import_circle():
    graph = _imports()
    assert "road_env.envs.plant" in graph and "road_env.envs.episodes" in graph["road_env.envs.plant"]
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])
