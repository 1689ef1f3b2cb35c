"""Sub-task controllers: each turns the tick's kinematics into one column of [q̈] or [q̇]."""

from softprio.tasks.axis_alignment import AxisAlignmentTask
from softprio.tasks.base import Task, TaskTerms
from softprio.tasks.damping import JointDampingTask
from softprio.tasks.frame_position import FramePositionTask
from softprio.tasks.gaze import GazeTask
from softprio.tasks.orientation import OrientationTask
from softprio.tasks.pose import FramePoseTask
from softprio.tasks.posture import PostureTask
from softprio.tasks.repulsion import RepulsionTask

__all__ = [
    "AxisAlignmentTask",
    "FramePoseTask",
    "FramePositionTask",
    "GazeTask",
    "JointDampingTask",
    "OrientationTask",
    "PostureTask",
    "RepulsionTask",
    "Task",
    "TaskTerms",
]
