"""The paper's no-tuning baseline (Sec. III-B)."""

from __future__ import annotations

import numpy as np

from softprio.tuners.base import TuningResult, WeightProblem, WeightTuner


class FixedWeights(WeightTuner):
    """Constant weights: α = 1 for every task by default, or the given weights in [0, 1]."""

    name = "fixed"
    compiled_ok = True  # needs nothing of the problem but its size

    def __init__(self, weights: np.ndarray | list[float] | None = None) -> None:
        self.weights = None if weights is None else np.asarray(weights, dtype=float)
        if self.weights is not None and (
            not np.isfinite(self.weights).all() or (self.weights < 0).any() or (self.weights > 1).any()
        ):
            raise ValueError(f"fixed weights must be finite and in [0, 1], got {self.weights}")

    def solve(self, problem: WeightProblem) -> TuningResult:
        n = problem.n_weights
        if self.weights is None:
            return TuningResult(np.ones(n), "fixed")
        if self.weights.size != n:
            raise ValueError(f"fixed weights: {self.weights.size} given for {n} tasks")
        return TuningResult(self.weights.copy(), "fixed")
