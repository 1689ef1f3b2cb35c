"""Suite ``table1``: the paper's Table I (QP vs BO solve time per tuning step, 2…10 weights).

Problems of each size come from :func:`softprio.bench.problems.make_controller`: the paper's
UR5 tasks plus extra position and posture tasks, the paper's two objectives and clearance
constraint, and the joint limits. States are taken along a closed-loop run with the QP tuner.
At each state the same tuning problem is solved by the QP tuner (DAQP) and by one BO step
(20 evaluations of the forecast objectives, as in the paper). ``softprio reproduce`` puts the
table in its report.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from softprio.bench.common import Table
from softprio.bench.problems import make_controller, start_configuration
from softprio.errors import SoftprioWarning
from softprio.forecast import Forecast
from softprio.sim import KinematicPlant
from softprio.tuners import QPTuner
from softprio.tuners.bayesian import BayesianTuner

SIZES = (2, 4, 6, 8, 10)
#: The paper's Table I [s]: dimension → (BO, QP).
PAPER = {
    2: (0.029272, 0.000169),
    4: (0.031663, 0.000354),
    6: (0.032729, 0.000581),
    8: (0.034362, 0.000913),
    10: (0.037663, 0.001456),
}


def measure(steps: int, sizes: tuple[int, ...] = SIZES, qp_repeats: int = 20) -> list[dict[str, float]]:
    """Per size: median and p95 of QP and BO time per tuning step [s], and their ratio."""
    rows = []
    for n in sizes:
        ctrl, scene, _ = make_controller("ur5", n, tuner=QPTuner())
        q0 = start_configuration(ctrl)
        plant = KinematicPlant(q0, np.zeros(q0.size), ctrl.dt, "acceleration")
        forecast = Forecast(ctrl)
        bo = BayesianTuner(evaluations=20, init_points=5, seed=n)
        qp = QPTuner()
        qp_times, bo_times = [], []
        for _ in range(steps):
            with warnings.catch_warnings():  # the states only feed the timing; their statuses do not matter
                warnings.simplefilter("ignore", SoftprioWarning)
                for _ in range(10):  # move on along the closed loop
                    plant.step(ctrl.tick(plant.q, plant.v, scene).command)
            ctrl.robot.update(plant.q, plant.v)
            ctrl.compute_columns(scene)
            problem = ctrl.build_problem(scene)[0]
            forecast.prepare(plant.q, plant.v, ctrl.columns, scene)
            for _ in range(qp_repeats):
                t0 = time.perf_counter()
                qp.solve(problem)
                qp_times.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            bo.optimise(forecast, n)
            bo_times.append(time.perf_counter() - t0)
            bo.advance()
        qp_med, bo_med = float(np.median(qp_times)), float(np.median(bo_times))
        rows.append({
            "weights": n,
            "qp_median_s": qp_med, "qp_p95_s": float(np.percentile(qp_times, 95)),
            "bo_median_s": bo_med, "bo_p95_s": float(np.percentile(bo_times, 95)),
            "ratio": bo_med / qp_med, "steps": steps,
            "paper_bo_s": PAPER[n][0], "paper_qp_s": PAPER[n][1], "paper_ratio": PAPER[n][0] / PAPER[n][1],
        })  # fmt: skip
    return rows


def table(rows: list[dict[str, float]]) -> Table:
    """Table I as a result table, measured beside the paper's numbers."""
    t = Table(
        "Table I: solve time per tuning step, QP (DAQP) vs Bayesian optimisation (20 evaluations)",
        ["weights", "QP median ms", "QP p95 ms", "BO median ms", "BO p95 ms", "BO / QP",
         "paper QP ms", "paper BO ms", "paper BO / QP"],
    )  # fmt: skip
    for r in rows:
        t.add(
            r["weights"], r["qp_median_s"] * 1e3, r["qp_p95_s"] * 1e3, r["bo_median_s"] * 1e3, r["bo_p95_s"] * 1e3,
            r["ratio"], r["paper_qp_s"] * 1e3, r["paper_bo_s"] * 1e3, r["paper_ratio"],
        )  # fmt: skip
    t.notes.append(
        f"{rows[0]['steps']} tuning steps per size along a closed-loop UR5 run (the paper's tasks plus extra "
        "position/posture tasks); QP: whole QPTuner.solve, 20 repeats per state; BO: one bayes_opt GP step with 20 "
        "forecast evaluations. The paper's numbers are from its Table I (another machine and implementation)."
    )
    return t


def run(quick: bool) -> list[Table]:
    """Measure Table I (2 steps per size with --quick, 20 otherwise)."""
    return [table(measure(2 if quick else 20))]
