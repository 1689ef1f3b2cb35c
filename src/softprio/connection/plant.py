"""softprio's own plants behind the robot connection: the real-time loop without hardware."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from softprio.connection.base import JointState, RobotConnection

if TYPE_CHECKING:
    from softprio.robot import Robot
    from softprio.sim.mujoco_plant import MujocoPlant
    from softprio.sim.plant import KinematicPlant


class PlantConnection(RobotConnection):
    """A :class:`~softprio.sim.plant.KinematicPlant` or :class:`~softprio.sim.mujoco_plant.MujocoPlant`
    as a robot: each :meth:`send` advances the plant by one control period, :meth:`read` returns
    its measured state with the simulated time as the robot's clock.

    The plant takes its own level (kinematic: ``acceleration`` or ``velocity``; MuJoCo:
    ``torque``); :meth:`hold` zeroes the joint speed at once (an ideal brake), and a period with
    no command (a dropped tick) is integrated with zero acceleration / the last velocity / zero
    torque, as the loop's safe command would be.
    """

    def __init__(self, plant: KinematicPlant | MujocoPlant, robot: Robot, level: str) -> None:
        self.plant, self.robot = plant, robot
        self.name = f"plant:{type(plant).__name__}"
        self.dof = robot.nv
        self.levels = (level,)
        self.period = float(plant.dt)
        self.v_max, self.a_max = robot.limits.v_max.copy(), robot.limits.a_max.copy()
        self.time = 0.0
        self.sent = 0

    def read(self) -> JointState:
        q, v = self.plant.measure()
        if self.robot.nq != self.robot.nv:  # a robot reports joint angles, not (cos θ, sin θ)
            q = self.robot.joint_positions(q)
        return JointState(q, v, self.time, time.monotonic())

    def send(self, level: str, command: np.ndarray, expiry: float) -> None:
        if level not in self.levels:
            raise ValueError(f"{self.name} takes {self.levels[0]}, not {level!r}")
        self.plant.step(command)
        self.time += self.period
        self.sent += 1

    def hold(self) -> None:
        if hasattr(self.plant, "set_state"):  # MuJoCo: its velocities are read through a copy
            self.plant.set_state(self.plant.q, np.zeros(self.dof))
        else:
            self.plant.v[:] = 0.0

    def close(self) -> None:
        pass
