"""Stall recovery: when the objectives stop decreasing short of the goal, drive the robot in
joint space to a posture that meets the goals, with every constraint still enforced.

Why: the sliding columns of :mod:`softprio.safety` let the objectives decrease along an active
boundary wherever the boundary point is not stationary for them, but two cases remain where a
controller that follows first-order rates cannot get on:

- a **constrained local minimum**: the goal lies behind a part of the boundary that the
  objectives would first have to rise to get round (measured: a UR5 whose tool rests 0.1 m
  short, where a local solve lowers f only from 0.0069 to 0.0049);
- a **limit cycle** along the boundary: the weights flip between columns with a period of a
  few tenths of a second while the hand stays millimetres short (measured on the Panda: the
  projected steepest descent still keeps 60 % of the gradient there, yet no mixture of the
  columns makes net progress).

The recovery, on when :attr:`SafetySettings.recover` is set:

1. **Detect** the stall online with the rule every run is judged by (:mod:`softprio.stall`):
   the objectives are not converged and none improved by its progress threshold over the last
   second. Recovery starts once a stall has lasted ``recover_after`` [s] more.
2. **Search** a witness posture q_g (:func:`softprio.posture_search.search_posture`, SLSQP from
   the current posture, then seeded random starts, nearest first) that meets the position and alignment
   goals to :data:`GOAL_FRACTION` of the success tolerances, keeps every inequality constraint with
   :data:`CLEARANCE` [m] to spare and stays :data:`LIMIT_MARGIN` [rad] inside the joint
   limits, in the scene the controller measures.
3. **Drive** to it: while recovering (driving or holding), the weight QP's objective is the
   objectives plus w ‖q − q_g‖ (compiled and reference ticks both), and the first posture task
   is redirected to q_g on every joint, so its column pulls straight to q_g and the sliding
   descent column slides towards it along active boundaries; the objectives keep the hand near
   its goal on the way (with ‖q − q_g‖ alone the Panda's hand left a 5 mm error for 38 mm).
   Clearance, limit and escape rows are exactly those of any tick: the path may be longer than
   the straight line, never less safe.
4. **Hold** q_g once q is within :data:`REACHED` [rad] of it, as long as the goals stay met
   there: with the objectives back at the same posture, the Panda drifted out of its tolerance
   again (the trade between position and alignment that made the stall). When the goals move
   on (unmet for a whole stall window: a target moved), the objectives resume and the posture task keeps q_g
   as its reference. A drive that stops making progress (‖q − q_g‖ fell by less than
   :data:`PROGRESS` [rad] over the last stall window, farther than :data:`NEAR` from q_g) or
   lasts :data:`MAX_DURATION` [s] ends too; then the posture task gets its old reference back.
   The posture task's mask is always restored. At most ``recover_searches`` searches are made.

The search runs between two ticks, in the controller's thread (its wall time is reported per
search, not in the tick times): on a robot it belongs in a planning thread while the stalled
arm holds, and nothing here assumes it returns within a tick. Every search and its outcome are
kept in :attr:`StallRecovery.events` and reported in a run's summary (``recovery``).
Fixed-base robots with nq = nv only (the search's condition); a scene needs a posture task.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from softprio.posture_search import PostureSearch, search_posture
from softprio.stall import ALIGNMENT_TOLERANCE, POSITION_TOLERANCE, StallMonitor

if TYPE_CHECKING:
    from softprio.objectives.base import Constraint, Objective
    from softprio.robot import Robot
    from softprio.safety import SafetySettings
    from softprio.scene import Scene
    from softprio.tasks.base import Task

#: The witness must meet the goals to this fraction of the success tolerances (at a boundary
#: the goals trade against each other: 0.5 found no witness in scenes that have one).
GOAL_FRACTION = 0.8
#: Margin every inequality constraint must keep at the witness [constraint units; m], accepted
#: down to CLEARANCE − SLACK (the solver's last digits).
CLEARANCE = 0.001
SLACK = 1e-4
#: Distance of the witness from the joint limits [rad or m].
LIMIT_MARGIN = 0.05
#: Joint-space distance ‖q − q_g‖ at which the recovery is done [rad].
REACHED = 0.01
#: Least decrease of ‖q − q_g‖ over a stall window that counts as progress [rad], required
#: farther than NEAR [rad] from q_g (closer, the drive converges until MAX_DURATION).
PROGRESS = 0.01
NEAR = 0.05
#: Longest recovery [s].
MAX_DURATION = 5.0
#: Weight w of the recovery objective w ‖q − q_g‖.
WEIGHT = 1.0
#: Random starts of the search after the current posture.
RANDOM_STARTS = 8
#: μ of the search's μ‖q − q_stall‖² [1/rad²]: of the postures that meet the goals, a near one
#: (without it SLSQP from the stalled posture went 0.53 rad away on the Panda, and the arm left
#: a 5 mm error for 38 mm on the way).
ANCHOR = 1e-3


@dataclass
class RecoveryEvent:
    """One search and what came of it."""

    #: Controller time of the search [s] (ticks × dt from the first tick).
    t_s: float
    found: bool
    #: Wall time of the search [s].
    search_s: float
    #: Starts the search tried.
    starts: int
    #: ‖q − q_g‖ at the start [rad] (None when nothing was found).
    distance_rad: float | None = None
    #: ``reached`` (q_g reached: held, then released when the goals move on), ``no_progress``,
    #: ``timeout``, ``not_found``, or ``running`` while it drives.
    outcome: str = "running"
    #: Time spent driving to q_g [s].
    duration_s: float = 0.0
    #: Time held at q_g after reaching it [s] (the hold ends when the goals move on).
    held_s: float = 0.0


def find_witness(
    robot: Robot,
    objectives: list[Objective],
    constraints: list[Constraint],
    scene: Scene,
    q: np.ndarray,
    seed: int = 0,
) -> PostureSearch:
    """The recovery's posture search from joint positions q (nv) [rad] in ``scene``: the goals
    to GOAL_FRACTION of the success tolerances, every inequality constraint CLEARANCE to spare,
    LIMIT_MARGIN inside the joint limits, nearest first (ANCHOR)."""
    return search_posture(
        robot, objectives, constraints, scene, q, GOAL_FRACTION * POSITION_TOLERANCE,
        GOAL_FRACTION * ALIGNMENT_TOLERANCE, seed=seed, random_starts=RANDOM_STARTS, clearance_m=CLEARANCE,
        slack_m=SLACK, limit_margin=LIMIT_MARGIN, local=True, anchor=ANCHOR,
    )  # fmt: skip


class StallRecovery:
    """The recovery state of one controller (see the module docstring). ``goal`` = (w, q_g)
    (1 + nv,), read by both tick implementations: w = 0 while not recovering."""

    def __init__(
        self,
        robot: Robot,
        tasks: list[Task],
        objectives: list[Objective],
        constraints: list[Constraint],
        dt: float,
        settings: SafetySettings,
    ) -> None:
        from softprio.tasks import PostureTask

        if robot.nq != robot.nv:
            raise ValueError(
                f"safety.recover: robot {robot.name!r} has nq {robot.nq} ≠ nv {robot.nv} (a floating base or "
                "continuous joints); the posture search needs a fixed base with revolute or prismatic joints"
            )
        postures = [t for t in tasks if isinstance(t, PostureTask)]
        if not postures:
            raise ValueError("safety.recover needs a posture task: its column is redirected to the recovery posture")
        if not objectives:
            raise ValueError("safety.recover needs objectives: a stall is judged by their errors")
        self.robot, self.objectives, self.constraints, self.dt = robot, objectives, constraints, float(dt)
        self.posture = postures[0]
        self.settings = settings
        self.monitor = StallMonitor([o.function.kind for o in objectives], dt)
        self.goal = np.zeros(1 + robot.nv)
        self.events: list[RecoveryEvent] = []
        self._ticks = 0
        self._saved: tuple[np.ndarray, np.ndarray] | None = None
        self._distances = np.zeros(self.monitor.window)
        self._driven = 0
        self._holding = False
        #: Stalled ticks before a search (recover_after).
        self._after = round(settings.recover_after / self.dt)

    @property
    def active(self) -> bool:
        """True while the recovery term w ‖q − q_g‖ is in the objective (driving or holding)."""
        return self.goal[0] > 0.0

    def observe(self, q: np.ndarray, errors: np.ndarray, scene: Scene) -> None:
        """After a tick: its joint positions q (nv) [rad], the objectives' errors and the
        measured scene. May start or end a recovery for the next tick."""
        self._ticks += 1
        if self.goal[0] > 0.0:
            self._follow(q, errors)
            return
        if not self.monitor.update(errors) or self.monitor.stalled_ticks <= self._after:
            return
        if len(self.events) >= self.settings.recover_searches:
            return
        if not scene.is_finite():
            return  # judge again on the next valid scene
        self._search(np.asarray(q, dtype=float), scene)

    def _search(self, q: np.ndarray, scene: Scene) -> None:
        start = time.perf_counter()
        res = find_witness(self.robot, self.objectives, self.constraints, scene, q, seed=len(self.events))
        event = RecoveryEvent(self._ticks * self.dt, res.found, time.perf_counter() - start, res.starts)
        self.events.append(event)
        self.monitor.reset()
        if not res.found:
            event.outcome = "not_found"
            return
        q_goal = np.asarray(res.q)
        event.distance_rad = float(np.linalg.norm(q - q_goal))
        self.goal[0], self.goal[1:] = WEIGHT, q_goal
        self._holding = False
        posture = self.posture
        self._saved = (posture.reference, posture.mask)
        posture.reference, posture.mask = q_goal, np.ones(self.robot.nv)
        self._driven = 0

    def _follow(self, q: np.ndarray, errors: np.ndarray) -> None:
        distance = float(np.linalg.norm(np.asarray(q) - self.goal[1:]))
        event = self.events[-1]
        if self._holding:
            event.held_s += self.dt
            self._unmet = 0 if self.monitor.converged(errors) else self._unmet + 1
            if self._unmet >= self.monitor.window:  # the goals moved on: unmet for a stall window
                self._end("reached", keep=True)
            return
        slot = self._driven % self._distances.size
        before = self._distances[slot] if self._driven >= self._distances.size else np.inf
        self._distances[slot] = distance
        self._driven += 1
        event.duration_s = self._driven * self.dt
        if distance <= REACHED:
            event.outcome = "reached"
            self._holding, self._unmet = True, 0
        elif before - distance < PROGRESS and distance > NEAR:
            self._end("no_progress", keep=False)
        elif event.duration_s >= MAX_DURATION:
            self._end("timeout", keep=False)

    def _end(self, outcome: str, keep: bool) -> None:
        self.events[-1].outcome = outcome
        assert self._saved is not None
        reference, mask = self._saved
        if keep:  # the witness met the goals: the posture task now prefers it
            reference = self.goal[1:].copy()
        self.posture.reference, self.posture.mask = reference, mask
        self.goal[:] = 0.0
        self._saved = None
        self._holding = False
        self.monitor.reset()

    def summary(self) -> dict:
        """Counts and events for a run's summary (``recovery``)."""
        outcomes = [e.outcome for e in self.events]
        return {
            "searches": len(self.events),
            "found": sum(e.found for e in self.events),
            "reached": outcomes.count("reached"),
            "time_s": float(sum(e.duration_s + e.held_s for e in self.events)),
            "max_search_s": max((e.search_s for e in self.events), default=0.0),
            "events": [asdict(e) for e in self.events],
        }
