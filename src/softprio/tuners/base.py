"""The robot-agnostic problem a weight tuner receives each tick, and what it returns."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class WeightProblem:
    """Everything linear in α at one tick.

    Predicted objective rate: cᵀα (plus terms independent of α); constraints
    ``lower ≤ A α ≤ upper`` (rows with lower == upper are equalities); 0 ≤ α ≤ 1 always.

    Attributes:
        cost: c (n_t,), [objective units] per unit weight.
        matrix: A (m, n_t).
        lower, upper: (m,) bounds; ±inf where a side is open.
        row_names: m labels (``clearance_tool0_ball``, ``vel[2]``, ...).
        alpha_prev: the previous tick's weights (n_t,).
        columns: the command columns U (nv, n_t), for tuners that need the command itself.
        slack_weights: (m,) relative penalty on violating each row when the problem is
            infeasible (None = all 1).
        forecast: for tuners with ``needs_forecast`` (Bayesian optimisation): φ(α, h), the
            weighted objectives predicted h seconds ahead, or a penalty on violation.
    """

    cost: np.ndarray
    matrix: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    row_names: list[str]
    alpha_prev: np.ndarray
    columns: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    slack_weights: np.ndarray | None = None
    forecast: Callable[[np.ndarray, float], float] | None = None

    @property
    def n_weights(self) -> int:
        """Number of task weights n_t."""
        return self.cost.size


@dataclass
class TuningResult:
    """The tuner's answer for one tick.

    ``status``: ``optimal`` (constraints hold), ``relaxed`` (the QP was infeasible and was
    solved again with penalised slack; ``slack`` is the largest violation, in the row's
    units), ``fallback`` (even the relaxed solve failed: α = previous α, clipped to [0,1]),
    ``fixed`` (no tuning), ``bo`` (a Bayesian-optimisation step) or ``held`` (α kept between BO
    retunes). ``solve_time`` [s] is the solver's own wall time.
    """

    alpha: np.ndarray
    status: str
    slack: float = 0.0
    solve_time: float = 0.0
    iterations: int = 0


class WeightTuner(ABC):
    """Turns a :class:`WeightProblem` into weights α ∈ [0, 1]ⁿᵗ."""

    name: str = "tuner"

    @abstractmethod
    def solve(self, problem: WeightProblem) -> TuningResult:
        """The weights for this tick."""
