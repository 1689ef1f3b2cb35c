"""The user guide and API reference (docs/, Sphinx + MyST) build without a warning, and the
guide's worked examples run and check their own results."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from sphinx.cmd.build import build_main

DOCS = Path(__file__).resolve().parents[1] / "docs"
GUIDES = sorted((DOCS / "guide").glob("*.md"))
#: The pages with worked examples (reference pages may have none).
EXAMPLES = [p for p in GUIDES if "```python\n" in p.read_text()]


def test_docs_build_without_warnings(tmp_path: Path) -> None:
    status = build_main(["-W", "--keep-going", "-q", "-b", "html", str(DOCS), str(tmp_path / "html")])
    assert status == 0
    api = (tmp_path / "html" / "api.html").read_text()
    for documented in ("safety_distance", "evaluate_pairs", "FramePositionTask", "run_episode", "fast_controller"):
        assert documented in api  # autodoc found the objects (a wrong path would be a warning, too)


def test_every_guide_page_is_in_the_table_of_contents() -> None:
    index = (DOCS / "index.md").read_text()
    assert all(f"guide/{p.stem}" in index for p in GUIDES)


@pytest.mark.parametrize("page", EXAMPLES, ids=lambda p: p.stem)
def test_guide_example_runs(page: Path) -> None:
    """The page's Python blocks, run in order in one namespace (a later block may use an earlier one's names)."""
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)
    namespace = {"__name__": "guide"}
    for block in blocks:
        exec(compile(block, str(page), "exec"), namespace)
