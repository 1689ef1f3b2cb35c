"""Robot connections: one interface (:class:`RobotConnection`) between the real-time loop and a
robot, for softprio's own plants, Franka (franky) and Universal Robots (ur_rtde)."""

from softprio.connection.base import LEVELS, Driver, HostReport, JointState, RobotConnection, parse_robot_address
from softprio.connection.direct import DirectConnection
from softprio.connection.hosted import HostedConnection
from softprio.connection.plant import PlantConnection

__all__ = [
    "LEVELS",
    "DirectConnection",
    "Driver",
    "HostReport",
    "HostedConnection",
    "JointState",
    "PlantConnection",
    "RobotConnection",
    "parse_robot_address",
]
