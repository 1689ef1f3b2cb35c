"""Weight tuners: each turns a robot-agnostic :class:`WeightProblem` into α ∈ [0, 1]ⁿᵗ."""

from softprio.tuners.base import TuningResult, WeightProblem, WeightTuner
from softprio.tuners.fixed import FixedWeights
from softprio.tuners.qp import QPTuner, make_tuner

__all__ = ["FixedWeights", "QPTuner", "TuningResult", "WeightProblem", "WeightTuner", "make_tuner"]
