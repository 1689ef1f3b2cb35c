"""README.md and docs/ describe the product as it is: short README, no dated or process wording.

History belongs in CHANGELOG.md, targets in the benchmarks' own notes; this checks the rest.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").rglob("*.md") if "_build" not in p.parts)]
README_MAX_LINES = 300

#: What a product page must not say, by kind; matched case-insensitively on the prose (code removed).
WORDING = {
    "date": r"\b(19|20)\d\d-[01]\d-[0-3]\d\b",
    "clock time": r"\b([01]?\d|2[0-3]):[0-5]\d\b",
    "today": r"\btoday'?s?\b",
    "this morning": r"\bthis (morning|afternoon|evening)\b",
    "tonight": r"\btonight\b",
    "yesterday": r"\byesterday\b",
    "target met": r"\btargets?\b(?:[^.\n|]|\.(?=\d)){0,80}\bmet\b",
    "before/now": r"\bnow\b|\bbefore\s*[),.;:]|\b(code|commit|change|run) before\b",
    "history": r"\bused to\b|\bthe latest (change|run|commit)\b|\b(earlier|latest|previous) runs?\b|\brun of\b",
    "session": r"\bsessions?\b",
}


def prose(text: str) -> str:
    """``text`` with fenced code blocks and inline code spans blanked, line for line (names such as
    methods stay allowed in code)."""
    text = re.sub(r"^```.*?^```", lambda m: "\n" * m[0].count("\n"), text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "``", text)


def problems(text: str) -> list[str]:
    """One line per dated or process wording found: '<kind>: <line number>: <match>'. Dates count in
    code too; the rest only in prose."""
    out = []
    for number, (raw, line) in enumerate(zip(text.splitlines(), prose(text).splitlines(), strict=True), start=1):
        for kind, pattern in WORDING.items():
            for match in re.finditer(pattern, raw if kind == "date" else line, flags=re.I):
                out.append(f"{kind}: {number}: {match[0]!r}")
    return out


@pytest.mark.parametrize(
    "planted,kind",
    [
        ("Latest full run (2026-12-17, AMD EPYC, 335 s):", "date"),
        ("the wrist in the run of 22:18 went 7 mm inside", "clock time"),
        ("in today's run the tick took 24 µs", "today"),
        ("Today the tick is compiled.", "today"),
        ("this morning's run of the earlier code", "this morning"),
        ("the campaigns finish tonight", "tonight"),
        ("yesterday's numbers", "yesterday"),
        ("The speed issue's target ≤ 4 on two workers is **met**", "target met"),
        ("target ≤ ×1.2 is not met either way", "target met"),
        ("the scenes' defaults now keep every row", "before/now"),
        ("the hands end 6 mm from their goals (15-19 mm before)", "before/now"),
        ("3.36 in the runs of the code before the change", "before/now"),
        ("its slack used to become a violation", "history"),
        ("What this session did: one compiled call", "session"),
    ],
)
def test_the_checker_finds_planted_wording(planted: str, kind: str) -> None:
    found = problems(f"# A page\n\nSome product text.\n\n{planted}\n")
    assert any(p.startswith(f"{kind}: 5:") for p in found), found


def test_the_checker_lets_product_text_and_code_through() -> None:
    text = (
        "Every buffer is allocated before it; sleep until 0.2 ms before the release.\n"
        "The campaigns run it as `qp-improved-unguarded` (a method name in code is allowed).\n"
        "```text\nsoftprio run fr3-static --live   # http://127.0.0.1:8080\n```\n"
        "A target of the benchmark is listed with its suite.\n"
    )
    assert problems(text) == []
    assert problems("```text\nrun of 2026-12-17\n```\n") == ["date: 2: '2026-12-17'"]


def test_readme_is_a_product_page_of_at_most_300_lines() -> None:
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines; move detail into docs/guide/"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_dated_or_process_wording(page: Path) -> None:
    found = problems(page.read_text())
    assert found == [], f"{page.relative_to(ROOT)}: {found} (history goes to CHANGELOG.md)"
