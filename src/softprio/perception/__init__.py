"""A camera in the loop: fiducial markers found in frames (rendered, recorded or live), their
poses, the obstacles and targets they are fixed to, and what the controller does about what the
camera has not seen (:mod:`softprio.perception.blind`). See ``docs/guide/camera.md``.

OpenCV and MuJoCo are imported when first needed (``pip install 'softprio[camera]'``)."""

from softprio.perception.blind import BlindGuard, BlindPolicy
from softprio.perception.camera import CameraIntrinsics, CameraMount, look_at
from softprio.perception.tracker import MarkerBinding, MarkerTracker

__all__ = ["BlindGuard", "BlindPolicy", "CameraIntrinsics", "CameraMount", "MarkerBinding", "MarkerTracker", "look_at"]
