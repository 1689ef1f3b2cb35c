"""The CLI commands, the README's Python example and the summary.json key table of the docs."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from softprio.cli import main
from softprio.runs import load_run
from softprio.scenario import validate

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
RUN_OUTPUTS = (ROOT / "docs" / "guide" / "run-outputs.md").read_text()


def test_scenarios_lists_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    assert "paper-static " in out and "paper-static-improved" in out


def test_show_prints_a_valid_resolved_scenario(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", "paper-static", "--set", "tuner.smoothing=0.25"]) == 0
    resolved = validate(yaml.safe_load(capsys.readouterr().out))
    assert resolved.tuner.smoothing == 0.25
    assert resolved.tasks[0].kp == 25.0


def test_run_writes_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code = main(
        [
            "run",
            "paper-static",
            "--method",
            "fixed",
            "--duration",
            "0.5",
            "--seed",
            "7",
            "--out",
            str(out),
            "--quiet",
            "--set",
            "tasks.0.kp=30",
        ]
    )
    assert code == 0
    assert {p.name for p in out.iterdir()} >= {
        "run.npz",
        "summary.json",
        "scenario.yaml",
        "alpha.png",
        "objectives.png",
    }
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "fixed" and summary["ticks"] == 50 and summary["seed"] == 7
    arrays, meta = load_run(out / "run.npz")
    assert arrays["q"].shape == (50, 6) and meta["tasks"] == summary["tasks"]
    np.testing.assert_array_equal(arrays["alpha"], 1.0)
    rerun = validate(yaml.safe_load((out / "scenario.yaml").read_text()))
    assert rerun.tasks[0].kp == 30.0
    assert "min clearance margin" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["run", "no-such-scene"], "no built-in scenario or file"),
        (["run", "paper-static", "--set", "robot.name=ur55", "--quiet"], "unknown robot 'ur55'"),
        (["run", "paper-static", "--set", "tasks.1.frame=tool9", "--quiet"], "no frame 'tool9'"),
        (["show", "paper-static", "--set", "control.dt=fast"], "field 'control.dt'"),
        (["run", "paper-static", "--reachability", "0", "0.02", "--quiet"], "--reachability needs two tolerances"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert err.count("\n") == 1 and err.startswith("softprio: error:")


def test_run_reports_the_goal_posture_search(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A ball beside and above the Panda's goal: the goal point is clear, no posture is."""
    argv = ["run", "panda-static", "--set", "world.obstacles.ball.motion.position=[0.35, 0.54, 0.31]",
            "--duration", "0.05", "--quiet", "--no-figures", "--reachability", "0.005", "0.02"]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "blocked")]) == 0
    search = json.loads((tmp_path / "blocked" / "summary.json").read_text())["goal"]["posture_search"]
    assert search["found"] is False and search["starts"] == 16 and len(search["q"]) == 7
    assert "goal posture search (16 starts): none found" in capsys.readouterr().out
    argv[3] = "world.obstacles.ball.motion.position=[0.6, 0.0, 0.3]"
    assert main([*argv, "--out", str(tmp_path / "free")]) == 0
    search = json.loads((tmp_path / "free" / "summary.json").read_text())["goal"]["posture_search"]
    assert search["found"] is True and search["position_m"] <= 0.005 and search["margin_m"] >= -1e-3


def test_console_script_runs() -> None:
    proc = subprocess.run([sys.executable, "-m", "softprio", "scenarios"], capture_output=True, text=True, check=True)
    assert "paper-static" in proc.stdout


def test_readme_python_example_runs(capsys: pytest.CaptureFixture[str]) -> None:
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert len(blocks) >= 1
    assert len(blocks[0].strip().splitlines()) <= 20
    exec(compile(blocks[0], "README-example", "exec"), {})
    assert capsys.readouterr().out.startswith("alpha")
    for k, block in enumerate(blocks[1:], start=2):  # the other snippets run as written too
        exec(compile(block, f"README-example-{k}", "exec"), {})


def _keys(d: dict, prefix: str = "") -> set[str]:
    """Dotted keys of a summary, with per-name levels replaced by '*'."""
    out = set()
    for k, v in d.items():
        name = "*" if prefix.rstrip(".") in {"constraints", "objectives", "physics.constraints"} else k
        if prefix.endswith(
            ("error_at_s.", "mean.", "final.", "max_abs_Nm.", "min_mesh_clearance_m.", "min_distance_to_centre_m.",
             "detections.", "occluded_frames.", "out_of_view_frames.", "missed_frames.", "longest_blind_s.")
        ):
            continue
        key = f"{prefix}{name}"
        out.add(key)
        if isinstance(v, dict):
            out |= _keys(v, key + ".")
    return out


@pytest.mark.parametrize("scenario", ["paper-static", "ur5-static-torque", "paper-dynamic-obstacle-camera"])
def test_every_summary_key_is_documented(tmp_path: Path, scenario: str) -> None:
    assert main(["run", scenario, "--duration", "0.1", "--out", str(tmp_path), "--quiet", "--no-figures"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    documented = set(re.findall(r"`([A-Za-z_.*0-9]+)`", RUN_OUTPUTS))
    groups = {
        "constraints",
        "constraints.*",
        "objectives",
        "objectives.*",
        "alpha",
        "qp",
        "timing_us",
        "timing_us.tick",
        "timing_us.solve",
        "torque",
        "physics",
        "physics.constraints",
        "physics.constraints.*",
    }
    missing = sorted(k for k in _keys(summary) - groups if k not in documented)
    assert missing == []
