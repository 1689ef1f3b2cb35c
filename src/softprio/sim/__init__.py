"""Simulation: plants, the true world and the sensor model."""

from softprio.sim.plant import KinematicPlant
from softprio.sim.sensor import SceneSensor
from softprio.sim.world import (
    CircularMotion,
    LinearMotion,
    Motion,
    Obstacle,
    RandomWaypointMotion,
    StaticMotion,
    World,
)

__all__ = [
    "CircularMotion",
    "KinematicPlant",
    "LinearMotion",
    "Motion",
    "Obstacle",
    "RandomWaypointMotion",
    "SceneSensor",
    "StaticMotion",
    "World",
]
