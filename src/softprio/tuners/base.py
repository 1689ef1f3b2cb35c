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
        joint_rows: G (m, nv), the rows in joint space: ``matrix = G @ columns``, so a
            joint-space correction δ of the command enters the rows as G δ.
        escape_metric: for escape authority (see :mod:`softprio.safety`): returns the SPD
            metric W (nv, nv) of δ; None = no escape, infeasible ticks are relaxed.
        loosening: (m,) ≥ 0, how far each row's upper bound may be raised when even the
            escape problem is infeasible: a constraint's speed-dependent tightening, k·t (the
            extra room it asks for is given up before its safety distance is). None = nothing.
        ranks: (n_t,) each weight's priority rank, its task's index in the task order (0 the
            first), −1 for a column without one (sliding columns); None = not given. Read by
            the QP tuner's ``priority`` rule.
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
    joint_rows: np.ndarray | None = None
    escape_metric: Callable[[], np.ndarray] | None = None
    loosening: np.ndarray | None = None
    ranks: np.ndarray | None = None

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
    ``fixed`` (no tuning), ``bo`` (a Bayesian-optimisation step), ``held`` (α kept between BO
    retunes) or ``escape`` (the α-QP was infeasible; every row holds for the command
    U α + ``correction``). ``solve_time`` [s] is the solver's own wall time.
    ``correction`` is the joint-space δ (nv,) of an ``escape`` or relaxed-escape tick (None
    otherwise); ``violated_rows`` names the rows that needed slack on a relaxed tick and
    ``loosened_rows`` those whose speed-dependent tightening was given up (escape or relaxed
    ticks where the tightened problem had no solution).
    """

    alpha: np.ndarray
    status: str
    slack: float = 0.0
    solve_time: float = 0.0
    iterations: int = 0
    correction: np.ndarray | None = None
    violated_rows: tuple[str, ...] = ()
    loosened_rows: tuple[str, ...] = ()


class WeightTuner(ABC):
    """Turns a :class:`WeightProblem` into weights α ∈ [0, 1]ⁿᵗ."""

    name: str = "tuner"
    #: True when the tuner solves the problem's rows (so the controller may add sliding
    #: columns and escape data, :mod:`softprio.safety`); fixed or scheduled weights do not.
    supports_safety: bool = False

    @abstractmethod
    def solve(self, problem: WeightProblem) -> TuningResult:
        """The weights for this tick."""
