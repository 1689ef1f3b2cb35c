"""Suite ``table1``: the paper's Table I (QP vs BO time per tuning step, 2…10 weights)."""

from __future__ import annotations

from softprio.bench.common import Table
from softprio.reproduce.table1 import measure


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
