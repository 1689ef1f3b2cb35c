"""Every JSON file softprio writes, and every committed one, is strict JSON: null where a number
does not exist (a solve that never ran, nothing converged), never NaN or Infinity."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from softprio.fileio import strict, strict_json
from softprio.runs import run_episode, write_run
from softprio.runs.recorder import load_run
from softprio.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _strict_load(path: Path) -> object:
    def refuse(constant: str) -> None:
        raise ValueError(f"{path}: non-standard JSON constant {constant}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_strict_replaces_non_finite_numbers() -> None:
    data = {"a": float("nan"), "b": [np.inf, -np.inf, np.float64(2.5)], "c": np.array([1.0, np.nan]), 3: np.int64(4)}
    assert strict(data) == {"a": None, "b": [None, None, 2.5], "c": [1.0, None], "3": 4}
    json.loads(strict_json(data), parse_constant=lambda c: pytest.fail(c))


@pytest.mark.parametrize("method", ["fixed", "qp"])
def test_run_outputs_are_strict_json(tmp_path: Path, method: str) -> None:
    sc = load_scenario("paper-static", [f"tuner.method={method}", "control.duration=0.3"])
    write_run(run_episode(sc), sc, tmp_path, figures=False)
    summary = _strict_load(tmp_path / "summary.json")
    if method == "fixed":  # no QP ever ran: its solve timings do not exist
        assert summary["timing_us"]["solve"] == {"median": None, "p99": None}
    _, meta = load_run(tmp_path / "run.npz")
    json.loads(json.dumps(meta), parse_constant=lambda c: pytest.fail(c))


def test_every_committed_json_file_is_strict() -> None:
    files = subprocess.run(["git", "ls-files", "*.json"], capture_output=True, text=True, cwd=ROOT).stdout.split()
    assert files, "the repository commits result files"
    for name in files:
        _strict_load(ROOT / name)


def test_run_folder_is_published_as_a_whole(tmp_path: Path) -> None:
    sc = load_scenario("paper-static", ["control.duration=0.2"])
    out = tmp_path / "run"
    write_run(run_episode(sc), sc, out, figures=False)
    (out / "view.html").write_text("kept")
    (tmp_path / ".run.tmp-leftover").mkdir()  # what a killed write leaves
    before = _strict_load(out / "summary.json")
    sc2 = load_scenario("paper-static", ["control.duration=0.3"])
    write_run(run_episode(sc2), sc2, out, figures=False)
    after = _strict_load(out / "summary.json")
    arrays, _ = load_run(out / "run.npz")
    assert before["ticks"] == 20 and after["ticks"] == 30 == len(arrays["t"])  # summary and run file agree
    assert (out / "view.html").read_text() == "kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary folder left
