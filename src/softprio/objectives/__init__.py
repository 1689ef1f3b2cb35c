"""Global objectives and constraints (paper eq. 10-11)."""

from softprio.objectives.axis_alignment import AxisAlignment
from softprio.objectives.base import Constraint, Evaluation, GlobalFunction, Objective
from softprio.objectives.clearance import Clearance
from softprio.objectives.collision_clearance import CollisionClearance, SelfCollisionClearance
from softprio.objectives.gaze_alignment import GazeAlignment
from softprio.objectives.pose_distance import PoseDistance
from softprio.objectives.segment_clearance import SegmentClearance
from softprio.objectives.target_distance import TargetDistance

__all__ = [
    "AxisAlignment",
    "Clearance",
    "CollisionClearance",
    "Constraint",
    "Evaluation",
    "GazeAlignment",
    "GlobalFunction",
    "Objective",
    "PoseDistance",
    "SegmentClearance",
    "SelfCollisionClearance",
    "TargetDistance",
]
