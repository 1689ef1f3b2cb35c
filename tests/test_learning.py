"""Offline-learned weights (CMA-ES) and their replay."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from softprio.cli import main
from softprio.errors import ScenarioError
from softprio.learning import evaluate, learn
from softprio.scenario import load_scenario
from softprio.tuners.scheduled import WeightSchedule

SHORT = ["tuner.method=fixed", "control.duration=2.0"]


def test_schedule_shapes_bounds_and_hold() -> None:
    rng = np.random.default_rng(0)
    sched = WeightSchedule("rbf", 3, 4.0, rng.uniform(0, 1, 12).tolist(), basis=4)
    values = np.array([sched.alpha(t) for t in np.linspace(0, 6, 61)])
    assert values.shape == (61, 3) and values.min() >= 0 and values.max() <= 1
    np.testing.assert_allclose(sched.alpha(5.0), sched.alpha(4.0))  # held after T
    const = WeightSchedule("constant", 3, 4.0, [0.1, 0.5, 0.9])
    np.testing.assert_array_equal(const.alpha(1.0), [0.1, 0.5, 0.9])
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        WeightSchedule("constant", 2, 1.0, [0.5, 1.5])
    with pytest.raises(ValueError, match="parameters for"):
        WeightSchedule("rbf", 2, 1.0, [0.5] * 3, basis=4)


def test_cma_improves_fitness_within_bounds() -> None:
    sc = load_scenario("paper-static", SHORT)
    result = learn(sc, "constant", population=6, generations=5, seed=1)
    curve = result.curve
    assert len(curve) == 5
    assert curve[-1]["mean"] < curve[0]["mean"]  # the population improves
    assert curve[-1]["best_so_far"] <= curve[0]["best"]
    assert curve[-1]["best_so_far"] == pytest.approx(result.fitness)
    assert all(0.0 <= p <= 1.0 for p in result.schedule.params)


def test_saved_weights_replay_the_learned_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "learned"
    args = ["learn", "paper-static", "--out", str(out), "--param", "rbf", "--basis", "3", "--population", "4",
            "--generations", "2", "--duration", "2.0", "--quiet"]  # fmt: skip
    assert main(args) == 0
    saved = json.loads((out / "weights.json").read_text())
    assert (out / "learning_curve.png").stat().st_size > 5000
    schedule = WeightSchedule.load(out / "weights.json")
    assert evaluate(load_scenario("paper-static", SHORT), schedule) == saved["fitness"]
    run_dir = tmp_path / "replay"
    assert main(["run", "paper-static", "--weights", str(out / "weights.json"), "--duration", "2.0",
                 "--out", str(run_dir), "--quiet"]) == 0  # fmt: skip
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["method"] == "learned" and summary["implementation"] == "compiled"


def test_bad_weights_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="weights file not found"):
        from softprio.scenario import build_episode

        build_episode(load_scenario("paper-static", ["tuner.method=learned", f"tuner.weights_file={tmp_path}/x.json"]))
    with pytest.raises(ScenarioError, match="needs weights_file"):
        load_scenario("paper-static", ["tuner.method=learned"])
    WeightSchedule("constant", 2, 1.0, [0.5, 0.5]).save(tmp_path / "w.json")
    from softprio.scenario import build_episode

    with pytest.raises(ScenarioError, match="weights for 2 tasks, the scenario has 3"):
        build_episode(load_scenario("paper-static", ["tuner.method=learned", f"tuner.weights_file={tmp_path}/w.json"]))


def test_parallel_generation_evaluation_gives_the_same_result() -> None:
    sc = load_scenario("paper-static", ["tuner.method=fixed", "control.duration=1.0"])
    serial = learn(sc, "constant", population=4, generations=2, seed=3)
    parallel = learn(sc, "constant", population=4, generations=2, seed=3, workers=2)
    assert parallel.curve == serial.curve
    assert parallel.schedule.params == serial.schedule.params


def test_fitness_runs_skip_only_the_post_run_checks() -> None:
    from softprio.runs import run_episode

    sc = load_scenario("paper-static-whole-arm", ["tuner.method=fixed", "control.duration=0.3"])
    full, bare = run_episode(sc), run_episode(sc, checks=False)
    assert bare.summary == {} and "margin_between_ticks" not in bare.arrays and full.summary
    for key in ("q", "v", "command", "alpha", "objective_error", "margin_true"):
        np.testing.assert_array_equal(bare.arrays[key], full.arrays[key])
