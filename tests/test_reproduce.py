"""`softprio reproduce --quick` and the paper scenarios with each of their methods."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from softprio.cli import main
from softprio.reproduce.report import EXPERIMENTS, SCENES

PAPER_RUNS = [
    ("paper-static", "qp"), ("paper-static", "fixed"), ("paper-static", "bo"),
    ("paper-dynamic-obstacle", "qp"), ("paper-dynamic-obstacle", "fixed"),
    ("paper-dynamic-target", "qp"), ("paper-dynamic-target", "fixed"),
]  # fmt: skip


@pytest.mark.parametrize("scenario,method", PAPER_RUNS, ids=[f"{s}-{m}" for s, m in PAPER_RUNS])
def test_paper_scenario_runs_with_method(scenario: str, method: str, tmp_path: Path) -> None:
    args = ["run", scenario, "--method", method, "--duration", "0.4", "--out", str(tmp_path), "--quiet"]
    if method == "bo":
        args += ["--set", "tuner.bo_evaluations=5"]
    assert main(args) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["method"] == method and summary["ticks"] == 40
    assert (tmp_path / "alpha.png").stat().st_size > 5000 and (tmp_path / "objectives.png").stat().st_size > 5000


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduction")
    assert main(["reproduce", "--quick", "--out", str(out), "--quiet"]) == 0
    return out


def test_report_has_every_section(quick_report: Path) -> None:
    text = (quick_report / "report.md").read_text()
    for heading in ["## Claims", "## Table I", "## Faithful and improved, side by side", *SCENES.values()]:
        assert heading in text
    for exp in EXPERIMENTS:
        assert (quick_report / "runs" / exp.key / "summary.json").is_file()
        assert f"runs/{exp.key}/view.html" in text and (quick_report / "runs" / exp.key / "view.html").is_file()
        for fig in ("alpha.png", "objectives.png"):
            assert f"runs/{exp.key}/{fig}" in text and (quick_report / "runs" / exp.key / fig).is_file()
    for scene in SCENES:
        assert (quick_report / f"compare-{scene}.png").is_file()
    assert text.count("| 2 |") >= 1 and "paper BO / QP" in text
    claims = text.split("## Claims", 1)[1].split("\n## ", 1)[0].splitlines()
    rows = [ln for ln in claims if ln.startswith("| ") and not ln.startswith("| paper's claim")]
    assert rows and all(re.search(r" \| (reproduced|\*\*not reproduced\*\*) \| \S", row) for row in rows)  # a verdict and evidence each
    assert {row.split(" | ")[1] for row in rows} == {"faithful", "improved"} and any("(Table I)" in row for row in rows)


def test_claims_are_computed_from_the_runs(quick_report: Path) -> None:
    """The fixed-weight claim's verdict and numbers follow the saved summary."""
    s = json.loads((quick_report / "runs" / "static-fixed" / "summary.json").read_text())
    line = next(ln for ln in (quick_report / "report.md").read_text().splitlines() if ln.startswith("| Fixed weights"))
    assert f"{s['min_margin_m'] * 1000:+.1f} mm" in line
    expected = s["min_margin_m"] < -1e-3 and s["time_to_converge_s"] is None
    assert ("| reproduced |" in line) == expected


def test_beyond_the_paper_section_follows_the_runs(quick_report: Path) -> None:
    from softprio.reproduce.beyond import METHODS
    from softprio.reproduce.beyond import SCENES as BEYOND

    text = (quick_report / "report.md").read_text()
    assert "## Beyond the paper" in text
    for scenario, _, _ in BEYOND:
        assert (quick_report / "beyond" / f"compare-{scenario}.png").is_file()
        for method in METHODS:
            s = json.loads((quick_report / "beyond" / f"{scenario}-{method}" / "summary.json").read_text())
            row = next(ln for ln in text.splitlines() if ln.startswith(f"| `{scenario}` | {method} |"))
            assert f"{s['min_margin_m'] * 1000:+.1f} mm" in row
    torque = json.loads((quick_report / "beyond" / "ur5-static-torque-qp" / "summary.json").read_text())
    assert torque["level"] == "torque" and torque["physics"]["engine"] == "mujoco"
