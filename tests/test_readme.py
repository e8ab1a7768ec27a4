"""The README's Python snippets run verbatim."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
SNIPPETS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_python_snippets():
    assert len(SNIPPETS) >= 3


def test_readme_snippets_run_verbatim_in_order():
    """As a reader runs them: one session, top to bottom (later snippets use earlier imports)."""
    namespace: dict = {"__name__": "__readme__"}
    for i, code in enumerate(SNIPPETS):
        exec(compile(code, f"README.md snippet {i}", "exec"), namespace)
