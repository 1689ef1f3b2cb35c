"""How a task or a global function describes itself to the compiled tick.

Each task and global function module holds its readable NumPy definition *and* a Numba function
that fills its rows in the compiled tick (``rows`` for tasks, ``value`` for functions), with the
fixed signatures below. The class says which one and with which numbers through
:meth:`compiled_form`, which returns a :class:`CompiledForm`: built-ins name their ``KIND``
(the kernel's static dispatch), a user's own class returns ``kind=USER`` and the kernel calls
its class attribute ``rows`` / ``value`` through a function pointer (:mod:`softprio.fast.extension`),
so a user's task or function is compiled too.

Task rows, for the task's error e (m ≤ 6 rows) at this tick::

    rows(level, q, v, pos, rot, jac, vel, drift, tgt, obs, ints, par, jm, rhs, col) -> m

- ``level``: 0 acceleration (and torque), 1 velocity;
- ``q``, ``v`` (nv,): joint positions [rad or m] and velocities;
- ``pos`` (nf, 3), ``rot`` (nf, 3, 3): the tracked frames' positions [m] and rotations (world);
- ``jac`` (nf, 6, nv): their LOCAL_WORLD_ALIGNED Jacobians (linear rows, then angular);
- ``vel`` (nf, 6): their velocities [m/s, rad/s]; ``drift`` (nf, 6): J̇q̇;
- ``tgt`` (n_targets, 6), ``obs`` (n_obstacles, 6): the scene's targets and obstacles,
  position [m] then velocity [m/s], world frame;
- ``ints`` (5,): (kind, frame slot, object index, axis, reserved) from :class:`CompiledForm`;
- ``par``: (k_p, k_d, λ, λ_max, ε) then the form's own ``floats``;
- writes J (m × nv) into ``jm[:m]`` and the law's right-hand side into ``rhs[:m]``:
  drift + k_d (J q̇ + ∂e/∂t) + k_p e at acceleration level, k_p e + ∂e/∂t at velocity level;
  the kernel then takes the damped least squares column −J⁺ rhs. Returns m; or returns 0 after
  writing the column itself into ``col`` (nv,) (a task whose J⁺ is known, e.g. posture).

Global function value (objectives and constraints g(q, t))::

    value(q, v, pos, rot, jac, vel, tgt, obs, ints, par, grad) -> (g, ∂g/∂t, reported error)

writing ∂g/∂q (nv,) into ``grad``; arguments as above, ``par`` the form's own ``floats``.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

#: The kind of a user's own task or function: the kernel calls the class's compiled ``rows`` /
#: ``value`` through its address.
USER = -1
#: Floats every task's ``par`` starts with: k_p, k_d, λ, λ_max, ε.
TASK_HEAD = 5
#: Entries of a form's ints: kind, frame slot, object index, axis, the user function's address.
INTS = 5


class CompiledForm(NamedTuple):
    """A task's or function's encoding for the compiled tick.

    Attributes:
        kind: the built-in's ``KIND``, or :data:`USER`.
        frame: the tracked frame's slot (:meth:`Slots.frame`).
        index: a target's or obstacle's row in the scene buffer (:meth:`Slots.target`,
            :meth:`Slots.obstacle`).
        axis: a frame axis (0 x, 1 y, 2 z), or a second frame's slot.
        floats: the form's own numbers (units as the class documents them).
    """

    kind: int
    frame: int = 0
    index: int = 0
    axis: int = 0
    floats: tuple[float, ...] | np.ndarray = ()


class Slots(Protocol):
    """Names resolved to the compiled tick's indices (given to :meth:`compiled_form`)."""

    nv: int

    def frame(self, name: str) -> int:
        """The slot of a tracked frame (tracked on first use)."""
        ...

    def target(self, name: str) -> int:
        """The row of a scene target."""
        ...

    def obstacle(self, name: str) -> int:
        """The row of a scene obstacle."""
        ...


class SceneSlots:
    """:class:`Slots` of a robot and a scene (targets and obstacles in the scene's order)."""

    def __init__(self, robot, targets: list[str], obstacles: list[str]) -> None:
        self._robot, self._targets, self._obstacles = robot, targets, obstacles
        self.nv = robot.nv

    def frame(self, name: str) -> int:
        return self._robot.track(name)

    def target(self, name: str) -> int:
        return self._targets.index(name)

    def obstacle(self, name: str) -> int:
        return self._obstacles.index(name)


def _scene_rows(points: dict) -> np.ndarray:
    """(n, 6) position and velocity rows of a scene's targets or obstacles, in its order."""
    return np.array([np.concatenate(points[n]) for n in points], dtype=float).reshape(-1, 6)


def reference_arguments(owner, robot, scene) -> tuple:
    """The arguments a compiled ``rows`` / ``value`` takes, from the robot's current kinematics
    and the scene (how the reference path runs a user's compiled task or function), and the form."""
    form = owner.compiled_form(SceneSlots(robot, list(scene.targets), list(scene.obstacles)))
    ints = np.array([form.kind, form.frame, form.index, form.axis, 0], dtype=np.int64)
    q = np.ascontiguousarray(robot.joint_positions(robot.q))
    kin = (robot.position, robot.rotation, robot.jacobian, robot.velocity)
    return form, ints, q, np.ascontiguousarray(robot.v), kin, robot.drift, _scene_rows(scene.targets), _scene_rows(
        scene.obstacles
    )
