"""A posture of a fixed-base robot that meets position and alignment goals with every
inequality constraint and joint limit kept: SLSQP from a start posture, then from seeded random
postures within the limits, stopping at the first that meets everything.

Used to judge whether a campaign scene's goal can be met at all
(:mod:`softprio.runs.reachability`) and, online, as the witness posture a stalled controller
recovers towards (:mod:`softprio.recovery`). A local search can miss a posture that exists; it
cannot declare one that does not, so every posture it returns as found comes with its margins.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from softprio.objectives import AxisAlignment, TargetDistance
from softprio.objectives.base import Constraint, Objective
from softprio.robot import Robot
from softprio.scene import Scene

#: Random starting postures tried after the start configuration.
RANDOM_STARTS = 15
#: SLSQP iteration cap per start.
MAX_ITERATIONS = 200


@dataclass
class PostureSearch:
    """The result of :func:`search_posture`."""

    #: True when a posture meets every tolerance with every constraint kept (within the slack).
    found: bool
    #: Starts tried (the start configuration first, then seeded random postures).
    starts: int
    #: The witness posture (joint positions [rad]) when found, else the best one seen.
    q: list[float] = field(default_factory=list)
    #: Its largest position error [m] and alignment error (1 − cos), and its worst constraint margin [m].
    position_m: float = float("nan")
    alignment: float = float("nan")
    margin_m: float = float("nan")
    #: Why nothing was checked (e.g. a floating base), empty otherwise.
    skipped: str = ""


def search_posture(
    robot: Robot,
    objectives: list[Objective],
    constraints: list[Constraint],
    scene: Scene,
    q_start: np.ndarray,
    position_m: float,
    alignment: float,
    slack_m: float = 0.0,
    seed: int = 0,
    random_starts: int = RANDOM_STARTS,
    clearance_m: float = 0.0,
    limit_margin: float = 0.0,
    local: bool = False,
    anchor: float = 0.0,
) -> PostureSearch:
    """Search a posture of ``robot`` at rest in ``scene`` (targets and obstacles where the scene
    has them) with every target distance objective ≤ ``position_m`` [m], every axis alignment
    objective's error ≤ ``alignment``, every inequality constraint's margin ≥ ``clearance_m``
    − ``slack_m`` [constraint units; m for clearances] and the joints at least ``limit_margin``
    [rad or m] inside their limits. SLSQP minimises the errors, scaled by their tolerances,
    under the constraints (asking for margins ≥ ``clearance_m``; gradients from the functions
    themselves), from ``q_start`` (joint positions, nv), then from ``random_starts`` postures
    drawn uniformly within the limits (seeded); it stops at the first posture that meets
    everything. ``local``: the k-th of n random starts is drawn k/n of the way from ``q_start``
    to the uniform draw, so that nearby postures are tried first. ``anchor`` μ ≥ 0 adds
    μ‖q − q_start‖² [1/rad²] to the cost, so that of the postures that meet the goals a near one
    is found rather than any (the errors then stay slightly above 0). The functions must be bound
    to a scene with the same objects. Leaves the robot's kinematics at the last posture tried.

    Fixed-base robots whose joints are all revolute or prismatic only (nq = nv); others are
    ``skipped``."""
    from scipy.optimize import minimize

    if robot.nq != robot.nv:
        return PostureSearch(False, 0, skipped="configuration space is not a vector space (nq ≠ nv)")
    goals = [o.function for o in objectives if isinstance(o.function, TargetDistance | AxisAlignment)]
    if not goals:
        return PostureSearch(True, 0, skipped="no position or alignment objective")
    constraints = [c for c in constraints if c.kind == "inequality"]
    tolerance = np.array([position_m if isinstance(g, TargetDistance) else alignment for g in goals])
    lim = robot.limits
    q_lo, q_hi = lim.q_min + limit_margin, lim.q_max - limit_margin
    zero = np.zeros(robot.nv)
    cache: dict[bytes, tuple] = {}

    def evaluate(q: np.ndarray) -> tuple:
        key = q.tobytes()
        if key not in cache:
            robot.update(q, zero)
            err, derr = np.zeros(len(goals)), np.zeros((len(goals), robot.nv))
            for i, g in enumerate(goals):
                ev = g.evaluate(robot, scene)
                if isinstance(g, TargetDistance):
                    err[i] = g.error(robot, scene)
                    # ∂d/∂q from either form: the norm's gradient, or ½d²'s divided by d.
                    derr[i] = ev.gradient if g.form == "norm" else ev.gradient / max(err[i], 1e-12)
                else:  # error 1 + g
                    err[i], derr[i] = 1.0 + ev.value, ev.gradient
            margin, dmargin = np.zeros(len(constraints)), np.zeros((len(constraints), robot.nv))
            for j, c in enumerate(constraints):
                ev = c.function.evaluate(robot, scene)
                margin[j], dmargin[j] = c.margin(ev.value), -ev.gradient
            cache.clear()
            cache[key] = (err, derr, margin, dmargin)
        return cache[key]

    q_anchor = np.asarray(q_start, dtype=float)

    def cost(q: np.ndarray) -> float:
        return float(np.sum((evaluate(q)[0] / tolerance) ** 2) + anchor * np.sum((q - q_anchor) ** 2))

    def cost_gradient(q: np.ndarray) -> np.ndarray:
        err, derr = evaluate(q)[:2]
        return 2.0 * (err / tolerance**2) @ derr + 2.0 * anchor * (q - q_anchor)

    rows = (
        [{"type": "ineq", "fun": lambda q: evaluate(q)[2] - clearance_m, "jac": lambda q: evaluate(q)[3]}]
        if constraints
        else []
    )
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(q_lo, -np.pi), np.minimum(q_hi, np.pi)
    starts = [np.asarray(q_start, dtype=float)]
    draws = [rng.uniform(lo, hi) for _ in range(random_starts)]
    if local:
        q0 = np.clip(starts[0], lo, hi)
        draws = [q0 + (k + 1) / random_starts * (d - q0) for k, d in enumerate(draws)]
    starts += draws
    best: PostureSearch | None = None
    for n, q0 in enumerate(starts, start=1):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # SLSQP's bound-clipping notices
            res = minimize(cost, np.clip(q0, q_lo, q_hi), jac=cost_gradient, method="SLSQP",
                           bounds=list(zip(q_lo, q_hi, strict=True)), constraints=rows,
                           options={"maxiter": MAX_ITERATIONS, "ftol": 1e-12})  # fmt: skip
        q = np.clip(res.x, q_lo, q_hi)
        err, _, margin, _ = evaluate(q)
        worst = float(margin.min()) if margin.size else float("inf")
        pos = [e for e, g in zip(err, goals, strict=True) if isinstance(g, TargetDistance)]
        ali = [e for e, g in zip(err, goals, strict=True) if isinstance(g, AxisAlignment)]
        found = bool(np.all(err <= tolerance) and worst >= clearance_m - slack_m)
        result = PostureSearch(found, n, q.tolist(), max(pos, default=0.0), max(ali, default=0.0), worst)
        if found:
            return result
        if best is None or (worst >= clearance_m - slack_m and cost(q) < cost(np.asarray(best.q))):
            best = result
    assert best is not None
    best.starts = len(starts)
    return best
