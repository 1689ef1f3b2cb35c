"""Panda and Talos scenes: many tasks on redundant robots, where the QP keeps every clearance
constraint and fixed weights break at least one (so the conflict is real)."""

from __future__ import annotations

import json

import pytest

from softprio.runs import run_episode, write_run
from softprio.runs.metrics import VIOLATION_TOLERANCE
from softprio.scenario import load_scenario

SCENES = ["panda-static", "panda-moving-obstacle", "talos-static", "talos-moving-obstacle"]


@pytest.mark.parametrize("name", SCENES)
def test_qp_keeps_every_clearance_and_fixed_weights_break_one(name: str, tmp_path) -> None:
    scenario = load_scenario(name)
    qp = run_episode(scenario)
    dof, tasks = len(qp.meta["joints"]), len(qp.meta["tasks"])
    assert tasks >= 8
    assert dof == (7 if name.startswith("panda") else 20)
    assert len(qp.meta["constraints"]) >= 3
    margins = {n: c["min_margin_m"] for n, c in qp.summary["constraints"].items()}
    assert min(margins.values()) >= -VIOLATION_TOLERANCE, margins
    assert qp.summary["qp"]["fallback_ticks"] == 0
    for objective in qp.summary["objectives"].values():
        if objective["type"] == "target_distance":
            assert objective["final_error"] < 0.02  # every hand ends within 2 cm of its goal

    fixed = run_episode(load_scenario(name, ["tuner.method=fixed"]))
    assert fixed.summary["min_margin_m"] < -4e-3
    worst_fixed = min(c["final_error"] for c in fixed.summary["objectives"].values() if c["type"] == "target_distance")
    assert worst_fixed > 0.1  # and it does not reach: the postures win

    write_run(qp, scenario, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["constraints"]) == set(margins)
    assert (tmp_path / "alpha.png").stat().st_size > 10_000
