"""Whether a scene's goals can be met at all: a search for a posture of the robot that meets the
position and alignment tolerances while keeping every clearance constraint and joint limit.

A goal point outside every safety distance can still be out of reach for the robot as a whole:
the links behind the tool may have nowhere to go (the hand must stay level and its fingers
0.1 m from a ball that sits beside the goal). Such a scene says nothing about a controller, so
a campaign counts it as unreachable — but only on evidence: a local search (SLSQP) from the
start posture and seeded random postures within the joint limits found no posture that meets
the tolerances with every constraint kept, and (:mod:`softprio.campaign.reachability`) no method
reached the goal in that scene. A local search can miss a posture that exists; it cannot
declare a posture that does not exist, so every "reachable" verdict comes with its witness.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from softprio.objectives import AxisAlignment, TargetDistance
from softprio.scenario.build import Episode
from softprio.scene import Scene

#: Random starting postures tried after the start configuration.
RANDOM_STARTS = 15
#: SLSQP iteration cap per start.
MAX_ITERATIONS = 200


@dataclass
class PostureSearch:
    """The result of :func:`posture_search`."""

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


def posture_search(
    ep: Episode,
    scene: Scene,
    position_m: float,
    alignment: float,
    slack_m: float = 0.0,
    seed: int = 0,
    random_starts: int = RANDOM_STARTS,
) -> PostureSearch:
    """Search a posture of ``ep``'s robot, at rest in ``scene`` (the true world: targets and
    obstacles at their positions), with every target distance objective ≤ ``position_m`` [m],
    every axis alignment objective's error ≤ ``alignment``, every inequality constraint's margin
    ≥ −``slack_m`` [m] and the joints within their limits (the search asks for margins ≥ 0 and
    accepts the solver's result down to −``slack_m``). SLSQP minimises the errors, scaled by
    their tolerances, under the constraints (gradients from the functions themselves) from the
    start configuration, then from ``random_starts`` postures drawn uniformly within the limits
    (seeded); it stops at the first posture that meets everything.

    The controller must be bound (``ep.controller.bind``) to a scene with the same obstacles.
    Fixed-base robots whose joints are all revolute or prismatic only (nq = nv); others are
    ``skipped``."""
    from scipy.optimize import minimize

    robot = ep.robot
    if robot.nq != robot.nv:
        return PostureSearch(False, 0, skipped="configuration space is not a vector space (nq ≠ nv)")
    goals = [o.function for o in ep.controller.objectives if isinstance(o.function, TargetDistance | AxisAlignment)]
    if not goals:
        return PostureSearch(True, 0, skipped="no position or alignment objective")
    constraints = [c for c in ep.controller.constraints if c.kind == "inequality"]
    tolerance = np.array([position_m if isinstance(g, TargetDistance) else alignment for g in goals])
    lim = robot.limits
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

    def cost(q: np.ndarray) -> float:
        return float(np.sum((evaluate(q)[0] / tolerance) ** 2))

    def cost_gradient(q: np.ndarray) -> np.ndarray:
        err, derr = evaluate(q)[:2]
        return 2.0 * (err / tolerance**2) @ derr

    rows = [{"type": "ineq", "fun": lambda q: evaluate(q)[2], "jac": lambda q: evaluate(q)[3]}] if constraints else []
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(lim.q_min, -np.pi), np.minimum(lim.q_max, np.pi)
    starts = [robot.joint_positions(np.asarray(ep.plant.q))]
    starts += [rng.uniform(lo, hi) for _ in range(random_starts)]
    best: PostureSearch | None = None
    for n, q0 in enumerate(starts, start=1):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # SLSQP's bound-clipping notices
            res = minimize(cost, np.clip(q0, lim.q_min, lim.q_max), jac=cost_gradient, method="SLSQP",
                           bounds=list(zip(lim.q_min, lim.q_max, strict=True)), constraints=rows,
                           options={"maxiter": MAX_ITERATIONS, "ftol": 1e-12})  # fmt: skip
        q = np.clip(res.x, lim.q_min, lim.q_max)
        err, _, margin, _ = evaluate(q)
        worst = float(margin.min()) if margin.size else float("inf")
        pos = [e for e, g in zip(err, goals, strict=True) if isinstance(g, TargetDistance)]
        ali = [e for e, g in zip(err, goals, strict=True) if isinstance(g, AxisAlignment)]
        found = bool(np.all(err <= tolerance) and worst >= -slack_m)
        result = PostureSearch(found, n, q.tolist(), max(pos, default=0.0), max(ali, default=0.0), worst)
        if found:
            return result
        if best is None or (worst >= -slack_m and cost(q) < cost(np.asarray(best.q))):
            best = result
    assert best is not None
    best.starts = len(starts)
    return best
