"""Suite ``solvers``: the same recorded sequence of tuning QPs, solved by every backend."""

from __future__ import annotations

import numpy as np

from softprio.bench.common import Table, alternate, stats_us
from softprio.runs import run_episode
from softprio.scenario import load_scenario
from softprio.tuners import QPTuner, TuningResult, WeightProblem

SOLVERS = ["daqp", "qpsolvers:daqp", "quadprog", "proxqp", "osqp", "piqp", "clarabel"]


class _Recording(QPTuner):
    """A QP tuner that keeps a copy of every problem it solves."""

    def __init__(self, **kw: object) -> None:
        super().__init__(**kw)  # type: ignore[arg-type]
        self.problems: list[WeightProblem] = []

    def solve(self, problem: WeightProblem) -> TuningResult:
        self.problems.append(
            WeightProblem(
                problem.cost.copy(), problem.matrix.copy(), problem.lower.copy(), problem.upper.copy(),
                problem.row_names, problem.alpha_prev.copy(), problem.columns.copy(), problem.slack_weights,
            )
        )  # fmt: skip
        return super().solve(problem)


def record(overrides: list[str]) -> list[WeightProblem]:
    """The tuning QPs of one reference run of paper-static."""
    import softprio.scenario.build as build

    sc = load_scenario("paper-static", [*overrides, "control.implementation=reference"])
    tuner = _Recording()
    original = build.make_tuner
    build.make_tuner = lambda method, **kw: tuner  # type: ignore[assignment]
    try:
        run_episode(sc)
    finally:
        build.make_tuner = original
    return tuner.problems


def _tuner(name: str) -> QPTuner:
    if name == "qpsolvers:daqp":
        from softprio.tuners.solvers import make_qpsolvers_backend

        return QPTuner(backend=make_qpsolvers_backend("daqp"))
    return QPTuner(solver=name)


def run(quick: bool) -> list[Table]:
    """Median solve time, failures and largest α deviation from native DAQP, per solver."""
    import warnings

    import qpsolvers

    warnings.filterwarnings("ignore", module=r"(qpsolvers|osqp|clarabel|piqp|proxsuite).*")
    tables = []
    for level in ("acceleration", "velocity"):
        problems = record([f"control.level={level}", "control.duration=1.0" if quick else "control.duration=8.0"])
        reference = [QPTuner().solve(p) for p in problems]
        table = Table(
            f"Tuning QPs of one paper-static run ({level} level): {len(problems)} QPs, "
            f"{problems[0].n_weights} weights, {problems[0].matrix.shape[0]} rows",
            ["solver", "median µs", "p99 µs", "failed", "relaxed", "max |α − α_daqp|", "max |Δcommand|"],
        )
        names = [s for s in SOLVERS if s.split(":")[-1] in qpsolvers.available_solvers or s == "daqp"]
        tuners = {name: _tuner(name) for name in names}
        times = alternate(
            {n: (lambda i, t=t, ps=problems: t.solve(ps[i])) for n, t in tuners.items()}, len(problems), 5
        )
        for name, tuner in tuners.items():
            results = [tuner.solve(p) for p in problems]
            failed = sum(r.status == "fallback" for r in results)
            relaxed = sum(r.status == "relaxed" for r in results)
            pairs = list(zip(results, reference, problems, strict=True))
            dev = max(float(np.abs(r.alpha - ref.alpha).max()) for r, ref, _ in pairs)
            dcmd = max(float(np.abs(p.columns @ (r.alpha - ref.alpha)).max()) for r, ref, p in pairs)
            st = stats_us(times[name])
            table.add(name, st["median_us"], st["p99_us"], failed, relaxed, dev, dcmd)
        table.notes.append(
            "Times are the whole QPTuner.solve (Q rule, matrices, solver call; relaxed re-solve when infeasible); "
            "'qpsolvers:daqp' is the same DAQP through qpsolvers, so its excess over 'daqp' is the wrapper overhead."
        )
        table.notes.append(
            "Solvers run at their default tolerances. Δcommand = max |[q̈](α − α_daqp)| [rad/s² or rad/s]: where Q is "
            "nearly flat (adaptive Q_ii = 0.5|c_i| + 1e-10) interior-point solvers may return another α with "
            "almost the same command."
        )
        tables.append(table)
    return tables
