"""The measured tables of README.md and docs/ are those the committed results give (`softprio tables`)."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from softprio.cli import main
from softprio.doctables import HIERARCHY_METHODS, TABLES, documents, refresh, stale

ROOT = Path(__file__).resolve().parents[1]


def test_committed_tables_are_up_to_date(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tables", "--check", "--root", str(ROOT)]) == 0, capsys.readouterr().out


def test_every_table_is_used_and_every_marker_is_known() -> None:
    text = "\n".join(p.read_text() for p in documents(ROOT))
    assert {name for name in TABLES if f"<!-- table:{name} -->" in text} == set(TABLES)
    with pytest.raises(ValueError, match="unknown table 'no-such-table'"):
        refresh("<!-- table:no-such-table -->\n<!-- /table -->\n", ROOT)


def _copy(tmp_path: Path) -> Path:
    """The documents and the results they are written from, in a repository of their own."""
    for rel in ("README.md", "docs", "benchmarks/results", "reproduction/report.md", "reproduction/safety"):
        src, dst = ROOT / rel, tmp_path / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns("_build", "*.npz", "*.png"))
        else:
            shutil.copy(src, dst)
    kept_apart = [s for folder in HIERARCHY_METHODS.values() for s in (ROOT / folder).glob("*/summary.json")]
    for summary in [*(ROOT / "campaigns").glob("*/summary.json"), *kept_apart]:
        for rel in (
            "summary.json",
            "campaign.json",
            *(str(p.relative_to(summary.parent)) for p in summary.parent.glob("learned/*/weights.json")),
        ):
            dst = tmp_path / summary.parent.relative_to(ROOT) / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy(summary.parent / rel, dst)
    return tmp_path


def test_a_changed_number_in_a_document_is_detected_and_rewritten(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    readme = root / "README.md"
    text = readme.read_text()
    start = text.index("<!-- table:bench-tick -->")
    row = text.index("| acceleration | compiled |", start)
    cell = row + len("| acceleration | compiled | ")  # the median's first digit
    changed = text[:cell] + ("8" if text[cell] != "8" else "9") + text[cell + 1 :]
    readme.write_text(changed)
    assert stale(root) == [readme]
    assert main(["tables", "--check", "--root", str(root)]) == 1
    assert main(["tables", "--root", str(root)]) == 0
    assert readme.read_text() == text and stale(root) == []


def test_a_changed_result_makes_the_documents_stale(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    path = root / "benchmarks" / "results" / "tick.json"
    data = json.loads(path.read_text())
    data["tables"][0]["rows"][0][2] = 999.0  # acceleration, compiled: median µs
    path.write_text(json.dumps(data))
    assert root / "README.md" in stale(root)
    summary = root / "campaigns" / "static-placements" / "summary.json"
    data = json.loads(summary.read_text())
    data["methods"]["qp-improved"]["worst_margin_m"] = -0.5
    summary.write_text(json.dumps(data))
    stale(root, write=True)
    text = (root / "README.md").read_text()
    assert "/ -500.0 mm |" in text and "| 999.0 |" in text and stale(root) == []


def test_each_table_names_its_source_once() -> None:
    for name, table in TABLES.items():
        lines = table(ROOT)
        assert lines[0].startswith("*") and "`" in lines[0], name  # the source (and machine) line
        assert sum("Measured on" in line or "From `" in line for line in lines) == 1, name
        source = re.search(r"`(benchmarks/results/\w+\.json)`", lines[0])
        if source:  # a benchmark: the machine its results file records
            machine = json.loads((ROOT / source[1]).read_text())["machine"]
            assert f"{machine['cpu']}, {machine['cores']} cores" in lines[0], name


def test_the_bar_against_hqp_names_what_a_method_misses() -> None:
    from softprio.doctables import _against_hqp

    def method(rate: float, ci: tuple[float, float], ttc: float | None, violations: float) -> dict:
        return {"success_rate_reachable": rate, "success_reachable_ci95": list(ci), "time_to_converge_median_s": ttc,
                "violation_rate": violations}  # fmt: skip

    hqp = method(1.0, (0.93, 1.0), 2.0, 0.0)
    assert _against_hqp(method(1.0, (0.93, 1.0), 2.2, 0.0), hqp) == "yes"
    assert _against_hqp(method(0.98, (0.9, 1.0), 2.0, 0.0), hqp) == "yes"  # both ≥ 98 %, intervals overlap
    assert _against_hqp(method(0.9, (0.79, 0.96), 2.62, 0.02), hqp) == "no: success 90 % < 100 %, time 1.31×, violations 2 %"
    assert _against_hqp(method(1.0, (0.93, 1.0), 2.0, 0.0), None) == "—"
