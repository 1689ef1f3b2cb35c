"""Clearance between the robot's collision geometry and an obstacle shape, or between two of
the robot's own geometries (self-collision), from coal distance queries (softprio.geometry)."""

from __future__ import annotations

import numpy as np

from softprio.errors import UnknownFrameError
from softprio.geometry import Shape
from softprio.objectives.base import Evaluation, GlobalFunction
from softprio.robot import Robot
from softprio.scene import Scene

#: An obstacle whose measured centre lies farther than this from the world origin [m] is taken
#: as far away: g = −‖p_o‖ with zero gradient (coal's distances are garbage at 1e300 m).
FAR = 1e4


class _PairClearance(GlobalFunction):
    """A clearance measured on one pair of the robot's collision model (bound by :meth:`bind`)."""

    @property
    def model(self):
        """The robot's collision model this function's pair lives in (after :meth:`bind`)."""
        return self._model

    @property
    def pair(self) -> int:
        """The index of this function's pair in :attr:`model` (after :meth:`bind`)."""
        return self._pair


class CollisionClearance(_PairClearance):
    """g = −d [m], d the signed distance between one robot collision geometry (the convex hull
    of its URDF mesh) and an obstacle's shape placed at its measured centre; as a constraint
    g ≤ −d_safe keeps the geometry d_safe from the obstacle's surface.

    With p_r the witness point on the robot and n the unit normal from the obstacle to the
    robot: ∂g/∂q = −nᵀ J_p(p_r) (p_r's Jacobian on its link) and ∂g/∂t = nᵀ ṗ_o (the obstacle
    translates with its measured velocity; its orientation is fixed). Both are exact where the
    witness points are unique (the hulls are strictly convex there) and one-sided on a face or
    edge contact, as for any distance between polytopes. The reported error is d [m].

    With ``separation_time`` T > 0 [s] the kept distance grows with the obstacle's measured
    approach speed: the evaluation's ``tightening`` is T max(0, nᵀ ṗ_o), and a constraint keeps
    d ≥ d_s + T·(approach speed) (speed and separation monitoring, as in ISO/TS 15066: a person
    closing in at v needs v·T more room, so that the arm clears the way early enough not to be
    pinned against another obstacle; one passing by or moving away needs none). Margins are
    still reported against d_s. The term is a bound that moves with the measurement: ∂g/∂q and
    ∂g/∂t are those of −d (the normal's rotation and the obstacle's acceleration are left out).
    """

    kind = "collision_clearance"
    #: Evaluated from Pinocchio's data (joint placements and Jacobians) alone, so the compiled
    #: tick can evaluate it without the reference robot's per-frame buffers.
    reads_data_only = True

    def __init__(
        self, geometry: str, obstacle: str, shape: Shape, name: str | None = None, separation_time: float = 0.0
    ) -> None:
        if not (np.isfinite(separation_time) and separation_time >= 0):
            raise ValueError(f"separation_time must be finite and ≥ 0 s, got {separation_time}")
        self.geometry = geometry
        self.obstacle = obstacle
        self.shape = shape
        self.separation_time = float(separation_time)
        self.name = name or f"collision_{geometry}_{obstacle}"

    def bind(self, robot: Robot, scene: Scene) -> None:
        if self.obstacle not in scene.obstacles:
            raise UnknownFrameError(f"{self.name}: the world has no obstacle {self.obstacle!r}")
        self._model = robot.collision
        self._model.add_obstacle(self.obstacle, self.shape)
        self._pair = self._model.pair(self.geometry, self.obstacle, obstacle=True)

    @property
    def from_centre(self) -> bool:
        """True when the obstacle is taken as its centre point (``measure_from: centre``)."""
        return self.shape.type == "sphere" and self.shape.radius == 0.0

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        return self.evaluate_above(robot, scene, None)

    def evaluate_above(self, robot: Robot, scene: Scene, floor: float | None) -> Evaluation:
        """Beyond the floor, g is the broad phase's over-estimate (CollisionModel.evaluate_pairs)."""
        p_o, v_o = scene.obstacles[self.obstacle]
        if not np.abs(p_o).max() <= FAR:  # coal's GJK returns garbage (0, −inf) at such coordinates
            return Evaluation(-float(np.linalg.norm(p_o)), np.zeros(robot.nv), 0.0)
        floors = None if floor is None else np.array([floor])
        value, grad, rate, tight = self._model.evaluate_pairs(
            np.array([self._pair]), {self.obstacle: p_o}, v_o[None], floors, np.array([self.separation_time])
        )
        return Evaluation(float(value[0]), grad[0], float(rate[0]), float(tight[0]))

    def error(self, robot: Robot, scene: Scene) -> float:
        return -self.evaluate(robot, scene).value


class SelfCollisionClearance(_PairClearance):
    """g = −d [m], d the signed distance between two of the robot's collision geometries
    (convex hulls). ∂g/∂q = −nᵀ (J_a(p_a) − J_b(p_b)), n the unit normal from b to a at the
    witness points p_a, p_b; ∂g/∂t = 0."""

    kind = "self_collision"
    reads_data_only = True

    def __init__(self, first: str, second: str, name: str | None = None) -> None:
        self.first, self.second = first, second
        self.name = name or f"self_{first}_{second}"

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._model = robot.collision
        self._pair = self._model.pair(self.first, self.second, obstacle=False)

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        return self.evaluate_above(robot, scene, None)

    def evaluate_above(self, robot: Robot, scene: Scene, floor: float | None) -> Evaluation:
        """Beyond the floor, g is the broad phase's over-estimate (CollisionModel.evaluate_pairs)."""
        floors = None if floor is None else np.array([floor])
        value, grad, _, _ = self._model.evaluate_pairs(np.array([self._pair]), {}, np.zeros((1, 3)), floors)
        return Evaluation(float(value[0]), grad[0], 0.0)

    def error(self, robot: Robot, scene: Scene) -> float:
        return -self.evaluate(robot, scene).value
