"""The paper's real-time Bayesian-optimisation baseline (Sec. III-C), on bayes_opt's GP.

Per tuning step: maximise −φ(α), φ(α) = Σ ε_i g_oi(q(t+h)) (a penalty, default 1000, where
the predicted motion breaks a constraint or a joint limit), over α ∈ [0, 1]ⁿᵗ with exactly
``evaluations`` evaluations (``init_points`` random, the rest by GP-UCB), and return the best
evaluated α. Between retunes α is held (status ``held``); the authors' code retuned at 10 Hz
and predicted 0.15 s ahead. The solve time recorded is the real wall time of the step.

The acquisition optimiser is run with 512 random candidates and one L-BFGS-B start, and the
GP kernel fit without restarts: with bayes_opt's defaults one step takes 4-35 s here.
"""

from __future__ import annotations

import contextlib
import io
import time

import numpy as np

from softprio.tuners.base import TuningResult, WeightProblem, WeightTuner


def _ucb():
    from bayes_opt import acquisition

    class FastUCB(acquisition.UpperConfidenceBound):
        def suggest(self, gp, target_space, n_random=512, n_smart=1, fit_gp=True, random_state=None):
            return super().suggest(gp, target_space, n_random=512, n_smart=1, fit_gp=fit_gp, random_state=random_state)

    return FastUCB()


class BayesianTuner(WeightTuner):
    """Weights by GP Bayesian optimisation of the forecast objectives, every ``retune_every`` ticks."""

    name = "bo"
    needs_forecast = True

    def __init__(
        self, evaluations: int = 20, init_points: int = 5, retune_every: int = 10, horizon: float = 0.15,
        seed: int = 0,
    ) -> None:  # fmt: skip
        if evaluations < 1 or not 0 <= init_points <= evaluations:
            raise ValueError("BO: need evaluations ≥ 1 and 0 ≤ init_points ≤ evaluations")
        if retune_every < 1 or not horizon > 0:
            raise ValueError("BO: retune_every must be ≥ 1 tick and horizon > 0 s")
        self.evaluations, self.init_points = int(evaluations), int(init_points)
        self.retune_every, self.horizon, self.seed = int(retune_every), float(horizon), int(seed)
        self._tick = 0
        self._step = 0

    def optimise(self, forecast, n: int) -> tuple[np.ndarray, float, int]:
        """Best α, its φ and the number of evaluations of one BO step."""
        from bayes_opt import BayesianOptimization

        names = [f"a{i:03d}" for i in range(n)]
        count = 0

        def target(**params: float) -> float:
            nonlocal count
            count += 1
            return -forecast(np.array([params[k] for k in names]), self.horizon)

        # NumPy's legacy generator (bayes_opt's) takes seeds below 2³²; a campaign's episode seeds
        # fill that range, so the step's seed wraps (unchanged for the small seeds used before).
        seed = (self.seed * 1_000_003 + self._step) % 2**32
        opt = BayesianOptimization(
            f=target, pbounds={k: (0.0, 1.0) for k in names}, acquisition_function=_ucb(),
            random_state=seed, verbose=0, allow_duplicate_points=True,
        )  # fmt: skip
        opt.set_gp_params(n_restarts_optimizer=0)
        # bayes_opt prints a line per repeated point (the acquisition often lands on a corner
        # of [0, 1]ⁿ); the points are legitimate, the printing is not wanted in a control loop.
        with contextlib.redirect_stdout(io.StringIO()):
            opt.maximize(init_points=self.init_points, n_iter=self.evaluations - self.init_points)
        best = opt.max
        return np.array([best["params"][k] for k in names]), -float(best["target"]), count

    def advance(self) -> None:
        """On to the next BO step, whose :meth:`optimise` draws its own seed (:meth:`solve` does
        this after each step; a caller of :meth:`optimise` alone, after each call)."""
        self._step += 1

    def solve(self, problem: WeightProblem) -> TuningResult:
        tick = self._tick
        self._tick += 1
        if tick % self.retune_every != 0:
            return TuningResult(np.clip(problem.alpha_prev, 0.0, 1.0), "held")
        if problem.forecast is None:
            raise ValueError("the BO tuner needs a forecast: run it through SoftPriorityController")
        start = time.perf_counter()
        alpha, _, count = self.optimise(problem.forecast, problem.n_weights)
        self.advance()
        return TuningResult(np.clip(alpha, 0.0, 1.0), "bo", 0.0, time.perf_counter() - start, count)
