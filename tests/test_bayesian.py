"""The Bayesian-optimisation baseline tuner (paper Sec. III-C) on bayes_opt's GP."""

from __future__ import annotations

import numpy as np
import pytest

from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario
from softprio.tuners import WeightProblem
from softprio.tuners.bayesian import BayesianTuner


class Recorder:
    """A forecast φ(α) = ‖α − α*‖² that records every α it is asked about."""

    def __init__(self, best: np.ndarray, forbidden: float | None = None) -> None:
        self.best, self.forbidden, self.calls = best, forbidden, []

    def __call__(self, alpha: np.ndarray, horizon: float) -> float:
        self.calls.append(alpha.copy())
        if self.forbidden is not None and alpha[0] > self.forbidden:
            return 1000.0
        return float(np.sum((alpha - self.best) ** 2))


def problem(forecast: Recorder, n: int = 3) -> WeightProblem:
    return WeightProblem(
        np.zeros(n), np.zeros((0, n)), np.zeros(0), np.zeros(0), [], np.full(n, 0.5), forecast=forecast
    )


def test_exact_evaluations_bounds_and_best_evaluated() -> None:
    fc = Recorder(np.array([0.2, 0.9, 0.6]))
    result = BayesianTuner(evaluations=12, init_points=4, seed=3).solve(problem(fc))
    assert len(fc.calls) == 12 and result.iterations == 12 and result.status == "bo"
    calls = np.array(fc.calls)
    assert calls.min() >= 0.0 and calls.max() <= 1.0
    scores = [np.sum((c - fc.best) ** 2) for c in calls]
    np.testing.assert_allclose(result.alpha, calls[int(np.argmin(scores))])
    assert result.solve_time > 0


def test_deterministic_for_a_seed() -> None:
    runs = [BayesianTuner(evaluations=8, seed=5).solve(problem(Recorder(np.full(3, 0.3)))).alpha for _ in range(2)]
    np.testing.assert_array_equal(runs[0], runs[1])
    other = BayesianTuner(evaluations=8, seed=6).solve(problem(Recorder(np.full(3, 0.3)))).alpha
    assert not np.array_equal(runs[0], other)
    # A campaign's episode seeds fill [0, 2³²): the largest one tunes too (each step seeded below 2³²).
    big = [BayesianTuner(evaluations=6, seed=2**32 - 1).solve(problem(Recorder(np.full(3, 0.3)))).alpha for _ in "ab"]
    np.testing.assert_array_equal(big[0], big[1])


def test_violating_predictions_are_penalised() -> None:
    """α₀ > 0.5 is forbidden (φ = 1000) though the unpenalised optimum is at α₀ = 0.9."""
    fc = Recorder(np.array([0.9, 0.5]), forbidden=0.5)
    result = BayesianTuner(evaluations=20, init_points=5, seed=1).solve(problem(fc, 2))
    assert result.alpha[0] <= 0.5


def test_holds_alpha_between_retunes() -> None:
    tuner = BayesianTuner(evaluations=3, init_points=3, retune_every=4)
    statuses = [tuner.solve(problem(Recorder(np.full(3, 0.3)))).status for _ in range(8)]
    assert statuses == ["bo", "held", "held", "held", "bo", "held", "held", "held"]


def test_forecast_penalises_constraint_and_limit_violations() -> None:
    ep = build_episode(load_scenario("paper-static"))
    ctrl, scene = ep.controller, ep.world.scene(0.0)
    ctrl.bind(scene)
    ctrl.tick(ep.plant.q, ep.plant.v, scene)
    from softprio.forecast import Forecast

    fc = Forecast(ctrl)
    fc.prepare(ep.plant.q, ep.plant.v, ctrl.columns, scene)
    assert fc(np.zeros(3), 0.15) == pytest.approx(
        sum(o.weight * o.function.evaluate(ctrl.robot, scene).value for o in ctrl.objectives)
    )
    # Far in the future the full command would break the acceleration or position limits.
    fc.U = fc.U * 1e3
    assert fc(np.ones(3), 0.15) == 1000.0


def test_bo_scenario_runs_and_records_steps() -> None:
    s = run_episode(
        load_scenario("paper-static", ["tuner.method=bo", "control.duration=0.3", "tuner.bo_evaluations=6"])
    ).summary
    assert s["qp"]["bo_steps"] == 3  # 10 Hz retune over 0.3 s at 100 Hz
    assert s["implementation"].startswith("reference (")
    assert s["timing_us"]["solve"]["median"] > 1000  # a BO step takes milliseconds at least
