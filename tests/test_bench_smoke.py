"""Every benchmark suite runs with --quick and saves its tables (no timing assertions)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from softprio.bench.runner import SUITES
from softprio.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("suite", SUITES)
def test_suite_quick(suite: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", suite, "--quick", "--out", str(tmp_path)]) == 0
    saved = json.loads((tmp_path / f"{suite}.json").read_text())
    assert saved["suite"] == suite and saved["tables"]
    for table in saved["tables"]:
        assert table["rows"] and all(len(r) == len(table["columns"]) for r in table["rows"])
    assert (tmp_path / f"{suite}.md").read_text().count("|") > 6
    assert "###" in capsys.readouterr().out


def test_unknown_suite_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "nope", "--quick"]) == 2
    assert "unknown benchmark suite" in capsys.readouterr().err


def test_benchmark_scripts_exist_for_every_suite() -> None:
    for suite in SUITES:
        script = ROOT / "benchmarks" / f"bench_{suite}.py"
        assert script.is_file()
        proc = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True)
        assert proc.returncode == 0 and "--quick" in proc.stdout
