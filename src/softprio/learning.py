"""Offline learning of task weights with CMA-ES (the approach of the paper's refs [10], [14]).

A whole episode is one fitness evaluation (Modugno et al. 2016 style):

    F = mean over ticks of Σ_j ε_j e_j(t)  +  1000 · (deepest constraint violation [m])
                                           +  1000 · (largest joint-position excess [rad])

with e_j the reported objective errors (distance [m], g_o2 + 1). CMA-ES (the ``cma``
package) searches the schedule parameters in [0, 1]; each generation's episodes are
evaluated in parallel on a Dask LocalCluster (the campaign machinery) when ``workers`` > 0,
else one after the other. Fitness is deterministic, so the result does not depend on it.

Restarts follow IPOP-CMA-ES (Auger & Hansen 2005): restart r starts from a uniform random
point with population ``population · 2^r``, so the budget in episodes is
``generations · population · (2^(restarts+1) − 1)``. The best schedule over all restarts wins.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from tqdm import tqdm

from softprio.fileio import atomic_write_text, strict_json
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


class LearningBudget(BaseModel):
    """How a schedule is learned: its parameterisation and the CMA-ES budget (see :func:`learn`).

    The defaults (8 RBFs per task, population 16, 150 generations: 2400 episodes) solve
    ``paper-static``, the scene the paper's premise is about: 1.1 mm from the goal, +1.0 mm of
    clearance, converged at 3.67 s (smaller budgets stop short: 4 RBFs × 16 × 40, 0.27 fitness)."""

    model_config = ConfigDict(extra="forbid")

    parameterisation: str = Field("rbf", pattern="^(constant|rbf)$")
    basis: int = Field(8, ge=2, le=64, description="RBF basis functions per task")
    population: int = Field(16, ge=2, le=4096)
    generations: int = Field(150, ge=1, le=10_000, description="per restart")
    restarts: int = Field(0, ge=0, le=8, description="IPOP restarts (population doubles each time)")
    seed: int = 0

    @property
    def episodes(self) -> int:
        """Fitness evaluations (episodes) the budget spends."""
        return self.generations * self.population * (2 ** (self.restarts + 1) - 1)


@dataclass
class LearnResult:
    """The best schedule found, its fitness, and the learning curve (one row per generation)."""

    schedule: WeightSchedule
    fitness: float
    curve: list[dict[str, float]]


def evaluate(scenario: Scenario, schedule: WeightSchedule) -> float:
    """Run the scenario with the schedule and return its fitness."""
    from softprio.runs import run_episode
    from softprio.scenario.build import build_robot

    robot = build_robot(scenario.robot)
    lim = robot.limits
    result = run_episode(scenario, tuner=ScheduledWeights(schedule, scenario.control.dt), checks=False)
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
    seed: int = 0, progress: bool = False, workers: int = 0, restarts: int = 0,
) -> LearnResult:  # fmt: skip
    """CMA-ES over the schedule parameters (``generations`` per run, ``restarts`` IPOP restarts);
    the best evaluated schedule is returned. ``workers`` > 0 evaluates each generation on a Dask
    LocalCluster of that many processes."""
    client = cluster = None
    if workers > 0:
        from dask.distributed import Client

        from softprio.cluster import local_cluster

        cluster = local_cluster(workers)
        client = Client(cluster)
    try:
        return _learn(scenario, parameterisation, basis, population, generations, seed, progress, client, restarts)
    finally:
        if client is not None:
            client.close()
            cluster.close()


def learn_with(
    scenario: Scenario, budget: LearningBudget, progress: bool = False, client: object | None = None
) -> LearnResult:
    """:func:`learn` with the settings of a :class:`LearningBudget`, each generation evaluated on
    an existing Dask ``client`` (None: in this process)."""
    b = budget
    return _learn(scenario, b.parameterisation, b.basis, b.population, b.generations, b.seed, progress, client,
                  b.restarts)  # fmt: skip


def _learn(
    scenario: Scenario, parameterisation: str, basis: int, population: int, generations: int, seed: int,
    progress: bool, client: object, restarts: int = 0,
) -> LearnResult:  # fmt: skip
    import cma

    if population < 2 or generations < 1 or restarts < 0:
        raise ValueError("learning needs population ≥ 2, generations ≥ 1 and restarts ≥ 0")
    n_tasks, duration = len(scenario.tasks), scenario.control.duration
    n = WeightSchedule.n_params(parameterisation, n_tasks, basis)
    rng = np.random.default_rng(seed)
    best: tuple[float, list[float]] = (np.inf, [])
    curve: list[dict[str, float]] = []
    evaluations = 0
    bar = tqdm(total=generations * (restarts + 1), desc="generations", disable=not progress, leave=False)
    for restart in range(restarts + 1):
        start = np.full(n, 0.5) if restart == 0 else rng.uniform(0.0, 1.0, n)
        es = cma.CMAEvolutionStrategy(
            start, 0.25,
            {"bounds": [0.0, 1.0], "popsize": population * 2**restart, "seed": seed + 1 + restart, "verbose": -9,
             "maxiter": generations},
        )  # fmt: skip
        for _ in range(generations):
            candidates = es.ask()
            schedules = [
                WeightSchedule(parameterisation, n_tasks, duration, np.clip(x, 0.0, 1.0).tolist(), basis)
                for x in candidates
            ]
            fitness = _evaluate_all(scenario, schedules, client)
            for sched, f in zip(schedules, fitness, strict=True):
                if f < best[0]:
                    best = (f, sched.params)
            es.tell(candidates, fitness)
            evaluations += len(fitness)
            curve.append({
                "generation": len(curve), "restart": restart, "evaluations": evaluations,
                "best": float(min(fitness)), "mean": float(np.mean(fitness)), "best_so_far": best[0],
            })  # fmt: skip
            bar.update()
    bar.close()
    return LearnResult(WeightSchedule(parameterisation, n_tasks, duration, best[1], basis), best[0], curve)


def _evaluate_all(scenario: Scenario, schedules: list[WeightSchedule], client: object) -> list[float]:
    if client is None:
        return [evaluate(scenario, sched) for sched in schedules]
    payload = scenario.model_dump_json()
    futures = [client.submit(_evaluate_json, payload, json.dumps(_fields(s)), pure=False) for s in schedules]
    return client.gather(futures)


def _fields(schedule: WeightSchedule) -> dict:
    return {
        "parameterisation": schedule.parameterisation, "n_tasks": schedule.n_tasks, "duration": schedule.duration,
        "params": schedule.params, "basis": schedule.basis,
    }  # fmt: skip


def save_learning(result: LearnResult, scenario: Scenario, out: Path, **extra: object) -> Path:
    """Write ``weights.json`` (replayable; ``extra`` fields recorded in it), ``learning.json`` and
    ``learning_curve.png``."""
    out.mkdir(parents=True, exist_ok=True)
    weights = out / "weights.json"
    result.schedule.save(weights, scenario=scenario.name, seed=scenario.seed, fitness=result.fitness, **extra)
    atomic_write_text(out / "learning.json", strict_json({"fitness": result.fitness, "curve": result.curve}))
    from softprio.runs.figures import plot_learning_curve

    plot_learning_curve(result.curve, out / "learning_curve.png", f"CMA-ES on {scenario.name}")
    return weights
