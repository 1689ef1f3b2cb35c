"""Weights given as a function of time: the result of offline learning (paper refs [10], [14]).

Two parameterisations, both with parameters in [0, 1]:

- ``constant``: α_i(t) = w_i (n_t parameters);
- ``rbf``: α_i(t) = Σ_k w_ik φ_k(t) / Σ_k φ_k(t) with K Gaussian basis functions per task,
  centres spread evenly over [0, T] and width T/(K − 1) (n_t·K parameters; a normalised
  RBF mixture of values in [0, 1] stays in [0, 1]). After T the weights keep α(T).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from softprio.errors import ScenarioError
from softprio.fileio import atomic_write_text
from softprio.tuners.base import TuningResult, WeightProblem, WeightTuner


@dataclass
class WeightSchedule:
    """α(t) from parameters; see the module docstring."""

    parameterisation: str
    n_tasks: int
    duration: float
    params: list[float]
    basis: int = 1

    def __post_init__(self) -> None:
        if self.parameterisation not in ("constant", "rbf"):
            raise ValueError(f"parameterisation must be 'constant' or 'rbf', got {self.parameterisation!r}")
        if self.parameterisation == "constant":
            self.basis = 1
        elif self.basis < 2:
            raise ValueError("an rbf schedule needs at least 2 basis functions per task")
        if len(self.params) != self.n_params(self.parameterisation, self.n_tasks, self.basis):
            raise ValueError(f"schedule: {len(self.params)} parameters for {self.n_tasks} tasks × {self.basis} basis")
        w = np.asarray(self.params, dtype=float)
        if not np.isfinite(w).all() or (w < 0).any() or (w > 1).any():
            raise ValueError("schedule parameters must be finite and in [0, 1]")
        self._w = w.reshape(self.n_tasks, self.basis)
        self._centres = np.linspace(0.0, self.duration, self.basis)
        self._width = self.duration / max(self.basis - 1, 1)

    @staticmethod
    def n_params(parameterisation: str, n_tasks: int, basis: int) -> int:
        """Number of parameters of a schedule."""
        return n_tasks * (1 if parameterisation == "constant" else basis)

    def alpha(self, t: float) -> np.ndarray:
        """Weights at time t [s]."""
        if self.basis == 1:
            return self._w[:, 0].copy()
        phi = np.exp(-0.5 * ((min(t, self.duration) - self._centres) / self._width) ** 2)
        return self._w @ phi / phi.sum()

    def save(self, path: Path, **extra: object) -> None:
        """Write the schedule (and any extra fields) as JSON, atomically."""
        atomic_write_text(path, json.dumps({**asdict(self), **extra}, indent=2))

    @classmethod
    def load(cls, path: str | Path) -> WeightSchedule:
        """Read a schedule written by :meth:`save`; errors name the file and the problem."""
        path = Path(path)
        if not path.is_file():
            raise ScenarioError(f"weights file not found: {path}")
        try:
            raw = json.loads(path.read_text())
            return cls(raw["parameterisation"], int(raw["n_tasks"]), float(raw["duration"]),
                       list(raw["params"]), int(raw.get("basis", 1)))  # fmt: skip
        except (ValueError, KeyError, TypeError) as exc:
            raise ScenarioError(f"weights file {path}: {exc}") from exc


class ScheduledWeights(WeightTuner):
    """No tuning at run time: α = schedule(t), t advancing by dt per tick."""

    name = "learned"
    compiled_ok = True  # needs only the tick count, not the problem

    def __init__(self, schedule: WeightSchedule, dt: float) -> None:
        self.schedule, self.dt = schedule, float(dt)
        self._tick = 0

    def solve(self, problem: WeightProblem) -> TuningResult:
        if problem.n_weights != self.schedule.n_tasks:
            raise ValueError(f"learned weights are for {self.schedule.n_tasks} tasks, the controller has "
                             f"{problem.n_weights}")  # fmt: skip
        alpha = self.schedule.alpha(self._tick * self.dt)
        self._tick += 1
        return TuningResult(alpha, "fixed")
