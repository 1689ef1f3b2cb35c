"""Offline learning of task weights with CMA-ES (the approach of the paper's refs [10], [14]).

A whole episode is one fitness evaluation (Modugno et al. 2016 style):

    F = mean over ticks of Σ_j ε_j e_j(t)  +  1000 · (deepest constraint violation [m])
                                           +  1000 · (largest joint-position excess [rad])

with e_j the reported objective errors (distance [m], g_o2 + 1). CMA-ES (the ``cma``
package) searches the schedule parameters in [0, 1]; each generation's episodes are
evaluated in parallel on a Dask LocalCluster (the campaign machinery) when ``workers`` > 0,
else one after the other. Fitness is deterministic, so the result does not depend on it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from softprio.runs import run_episode
from softprio.runs.recorder import atomic_write_text, strict_json
from softprio.scenario import Scenario
from softprio.tuners.scheduled import ScheduledWeights, WeightSchedule

VIOLATION_PENALTY = 1000.0


def episode_fitness(arrays: dict[str, np.ndarray], meta: dict, q_min: np.ndarray, q_max: np.ndarray) -> float:
    """F of one episode (lower is better); see the module docstring."""
    weights = np.array([o["weight"] for o in meta["objectives"]])
    objective = float(np.mean(arrays["objective_error"] @ weights)) if weights.size else 0.0
    margins = arrays["margin_true"]
    violation = float(max(0.0, -margins.min())) if margins.size else 0.0
    q = arrays["q"]
    excess = float(max(0.0, (q - q_max).max(), (q_min - q).max()))
    return objective + VIOLATION_PENALTY * (violation + excess)


@dataclass
class LearnResult:
    """The best schedule found, its fitness, and the learning curve (one row per generation)."""

    schedule: WeightSchedule
    fitness: float
    curve: list[dict[str, float]]


def evaluate(scenario: Scenario, schedule: WeightSchedule) -> float:
    """Run the scenario with the schedule and return its fitness."""
    from softprio.scenario.build import build_robot

    robot = build_robot(scenario.robot)
    lim = robot.limits
    result = run_episode(scenario, tuner=ScheduledWeights(schedule, scenario.control.dt))
    arrays = result.arrays
    if robot.continuous.size:  # limits are on joint positions (nv), q is the configuration (nq)
        arrays = {**arrays, "q": np.array([robot.joint_positions(q) for q in arrays["q"]])}
    return episode_fitness(arrays, result.meta, lim.q_min, lim.q_max)


def _evaluate_json(scenario_json: str, schedule_json: str) -> float:
    """:func:`evaluate` on serialised arguments (for Dask workers)."""
    sched = json.loads(schedule_json)
    return evaluate(Scenario.model_validate_json(scenario_json), WeightSchedule(**sched))


def learn(
    scenario: Scenario, parameterisation: str = "rbf", basis: int = 4, population: int = 8, generations: int = 10,
    seed: int = 0, progress: bool = False, workers: int = 0,
) -> LearnResult:  # fmt: skip
    """CMA-ES over the schedule parameters; the best evaluated schedule is returned.
    ``workers`` > 0 evaluates each generation on a Dask LocalCluster of that many processes."""
    client = cluster = None
    if workers > 0:
        from dask.distributed import Client, LocalCluster

        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None, silence_logs=40)
        client = Client(cluster)
    try:
        return _learn(scenario, parameterisation, basis, population, generations, seed, progress, client)
    finally:
        if client is not None:
            client.close()
            cluster.close()


def _learn(
    scenario: Scenario, parameterisation: str, basis: int, population: int, generations: int, seed: int,
    progress: bool, client: object,
) -> LearnResult:  # fmt: skip
    import cma

    if population < 2 or generations < 1:
        raise ValueError("learning needs population ≥ 2 and generations ≥ 1")
    n_tasks, duration = len(scenario.tasks), scenario.control.duration
    n = WeightSchedule.n_params(parameterisation, n_tasks, basis)
    es = cma.CMAEvolutionStrategy(
        np.full(n, 0.5), 0.25,
        {"bounds": [0.0, 1.0], "popsize": population, "seed": seed + 1, "verbose": -9, "maxiter": generations},
    )  # fmt: skip
    best: tuple[float, list[float]] = (np.inf, [])
    curve = []
    for generation in tqdm(range(generations), desc="generations", disable=not progress, leave=False):
        candidates = es.ask()
        schedules = [
            WeightSchedule(parameterisation, n_tasks, duration, np.clip(x, 0.0, 1.0).tolist(), basis)
            for x in candidates
        ]
        if client is None:
            fitness = [evaluate(scenario, sched) for sched in schedules]
        else:
            payload = scenario.model_dump_json()
            futures = [client.submit(_evaluate_json, payload, json.dumps(_fields(s)), pure=False) for s in schedules]
            fitness = client.gather(futures)
        for sched, f in zip(schedules, fitness, strict=True):
            if f < best[0]:
                best = (f, sched.params)
        es.tell(candidates, fitness)
        curve.append({"generation": generation, "best": float(min(fitness)), "mean": float(np.mean(fitness)),
                      "best_so_far": best[0]})  # fmt: skip
    return LearnResult(WeightSchedule(parameterisation, n_tasks, duration, best[1], basis), best[0], curve)


def _fields(schedule: WeightSchedule) -> dict:
    return {
        "parameterisation": schedule.parameterisation, "n_tasks": schedule.n_tasks, "duration": schedule.duration,
        "params": schedule.params, "basis": schedule.basis,
    }  # fmt: skip


def save_learning(result: LearnResult, scenario: Scenario, out: Path) -> Path:
    """Write ``weights.json`` (replayable), ``learning.json`` and ``learning_curve.png``."""
    out.mkdir(parents=True, exist_ok=True)
    weights = out / "weights.json"
    result.schedule.save(weights, scenario=scenario.name, seed=scenario.seed, fitness=result.fitness)
    atomic_write_text(out / "learning.json", strict_json({"fitness": result.fitness, "curve": result.curve}))
    from softprio.runs.figures import plot_learning_curve

    plot_learning_curve(result.curve, out / "learning_curve.png", f"CMA-ES on {scenario.name}")
    return weights
