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

import numpy as np

from softprio.posture_search import RANDOM_STARTS, PostureSearch, search_posture
from softprio.scenario.build import Episode
from softprio.scene import Scene

__all__ = ["PostureSearch", "posture_search"]


def posture_search(
    ep: Episode,
    scene: Scene,
    position_m: float,
    alignment: float,
    slack_m: float = 0.0,
    seed: int = 0,
    random_starts: int = RANDOM_STARTS,
) -> PostureSearch:
    """:func:`softprio.posture_search.search_posture` for ``ep``'s robot, objectives and
    constraints, from its plant's start posture, in ``scene`` (the true world: targets and
    obstacles at their positions); margins ≥ −``slack_m`` [m] are accepted. The controller must
    be bound (``ep.controller.bind``) to a scene with the same obstacles."""
    ctrl = ep.controller
    q0 = ep.robot.joint_positions(np.asarray(ep.plant.q))
    return search_posture(ep.robot, ctrl.objectives, ctrl.constraints, scene, q0, position_m, alignment,
                          slack_m=slack_m, seed=seed, random_starts=random_starts)  # fmt: skip
