"""Clearance of a link, modelled as a capsule between two frames, from a spherical obstacle.

Constraining one point per obstacle (the paper) leaves the rest of the arm unprotected: in
paper-static the wrist passes 5-8 cm into the safety sphere while the tool keeps its
distance. A capsule per link closes that gap.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from softprio.encoding import CompiledForm, Slots
from softprio.errors import UnknownFrameError
from softprio.objectives.base import Evaluation, GlobalFunction
from softprio.robot import Robot
from softprio.scene import Scene


def closest_on_segment(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, float]:
    """The point of segment [a, b] closest to p, and its parameter s ∈ [0, 1]."""
    ab = b - a
    denom = float(ab @ ab)
    s = 0.0 if denom < 1e-18 else min(max(float((p - a) @ ab) / denom, 0.0), 1.0)
    return a + s * ab, s


class SegmentClearance(GlobalFunction):
    """g = −(‖c − p_o‖ − r) [m] with c the point of the segment between the origins of
    ``frame_a`` and ``frame_b`` closest to the obstacle centre p_o and r the capsule radius.

    With n = (c − p_o)/‖c − p_o‖ and s the segment parameter of c:
    ∂g/∂q = −nᵀ((1 − s) J_a + s J_b) (the change of s does not count: at an interior
    minimum n ⟂ b − a, at an end s is fixed) and ∂g/∂t = nᵀ ṗ_o.
    """

    kind = "segment_clearance"

    def __init__(self, frame_a: str, frame_b: str, obstacle: str, radius: float = 0.0, name: str | None = None) -> None:
        if radius < 0:
            raise ValueError("segment clearance: radius must be ≥ 0 m")
        self.frame_a, self.frame_b, self.obstacle, self.radius = frame_a, frame_b, obstacle, float(radius)
        self.frame = frame_a  # for run meta and the replay's trail
        self.name = name or f"clearance_{frame_a}_{frame_b}_{obstacle}"

    def bind(self, robot: Robot, scene: Scene) -> None:
        self._ka, self._kb = robot.track(self.frame_a), robot.track(self.frame_b)
        if self.obstacle not in scene.obstacles:
            raise UnknownFrameError(f"{self.name}: the world has no obstacle {self.obstacle!r}")

    def _closest(self, robot: Robot, scene: Scene) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
        p_o, v_o = scene.obstacles[self.obstacle]
        c, s = closest_on_segment(robot.position[self._ka], robot.position[self._kb], p_o)
        return c - p_o, s, p_o, v_o

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        diff, s, _, v_o = self._closest(robot, scene)
        d = float(np.linalg.norm(diff))
        n = diff / max(d, 1e-12)
        jac = (1.0 - s) * robot.jacobian[self._ka, :3] + s * robot.jacobian[self._kb, :3]
        return Evaluation(-(d - self.radius), -(n @ jac), float(n @ v_o))

    def values_from_positions(self, positions: np.ndarray, obstacles: dict[str, np.ndarray]) -> np.ndarray:
        a, b, p = positions[:, self._ka], positions[:, self._kb], obstacles[self.obstacle]
        ab = b - a
        denom = np.einsum("ij,ij->i", ab, ab)
        s = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(denom < 1e-18, 1.0, denom), 0.0, 1.0)
        s[denom < 1e-18] = 0.0
        return -(np.linalg.norm(a + s[:, None] * ab - p, axis=1) - self.radius)

    def error(self, robot: Robot, scene: Scene) -> float:
        return float(np.linalg.norm(self._closest(robot, scene)[0])) - self.radius

    def compiled_form(self, slots: Slots) -> CompiledForm:
        return CompiledForm(KIND, slots.frame(self.frame_a), slots.obstacle(self.obstacle), slots.frame(self.frame_b),
                            (self.radius,))  # fmt: skip


#: The kernel's dispatch code of :class:`SegmentClearance`.
KIND = 3


@njit(cache=True)
def value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad):
    """The compiled :class:`SegmentClearance`: ints = (kind, frame a, obstacle, frame b),
    par = (capsule radius [m])."""
    nv, k, obj, kb = grad.size, ints[1], ints[2], ints[3]
    ab = pos[kb] - pos[k]
    ao = obs[obj, :3] - pos[k]
    denom = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2]
    s = 0.0 if denom < 1e-18 else min(max((ao[0] * ab[0] + ao[1] * ab[1] + ao[2] * ab[2]) / denom, 0.0), 1.0)
    dx = pos[k, 0] + s * ab[0] - obs[obj, 0]
    dy = pos[k, 1] + s * ab[1] - obs[obj, 1]
    dz = pos[k, 2] + s * ab[2] - obs[obj, 2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    inv = 1.0 / max(d, 1e-12)
    nx, ny, nz = dx * inv, dy * inv, dz * inv
    for c in range(nv):
        ja = nx * jac[k, 0, c] + ny * jac[k, 1, c] + nz * jac[k, 2, c]
        jb = nx * jac[kb, 0, c] + ny * jac[kb, 1, c] + nz * jac[kb, 2, c]
        grad[c] = -((1.0 - s) * ja + s * jb)
    rate = nx * obs[obj, 3] + ny * obs[obj, 4] + nz * obs[obj, 5]
    return -(d - par[0]), rate, d - par[0]
