"""From a scenario's ``connection`` block to a robot connection and a real-time run."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING

from softprio.connection.base import RobotConnection
from softprio.realtime.loop import LoopSettings, run_on_robot
from softprio.runs.output import RunResult
from softprio.scenario import Scenario, build_episode
from softprio.scenario.schema import ConnectionSpec

if TYPE_CHECKING:
    from softprio.controller import Controller
    from softprio.live import LiveView


def loop_settings(spec: ConnectionSpec) -> LoopSettings:
    """The loop's settings from the scenario's connection block: every field the two share by
    name (the block's others, such as the host address, are the connection's)."""
    shared = {f.name for f in dataclasses.fields(LoopSettings)} & set(ConnectionSpec.model_fields)
    return LoopSettings(paced=True, **{name: getattr(spec, name) for name in shared})


def open_connection(scenario: Scenario) -> RobotConnection:
    """The robot the scenario's connection block names (``plant``: its own plant, built fresh).
    Raises :class:`~softprio.errors.ConnectionLostError` when the robot does not answer."""
    spec = scenario.connection
    if spec.type == "plant":
        from softprio.connection.plant import PlantConnection

        ep = build_episode(scenario)
        return PlantConnection(ep.plant, ep.robot, ep.controller.level)
    if spec.type not in ("franka", "ur"):
        raise ValueError(f"connection type {spec.type!r} is a simulation: run it with softprio.runs.run_episode")
    options = {"realtime": spec.realtime} if spec.type == "franka" else {"frequency": spec.frequency}
    if spec.process == "inline":
        from softprio.connection.direct import DirectConnection
        from softprio.connection.host import make_driver

        return DirectConnection(make_driver(spec.type, spec.host or "", options), f"{spec.type}:{spec.host}")
    from softprio.connection.hosted import HostedConnection

    return HostedConnection(spec.type, spec.host or "", options, watchdog=spec.watchdog, cpus=spec.host_cpus)


def run_connected(
    scenario: Scenario,
    wrap: Callable[[Controller], Controller] | None = None,
    live: LiveView | None = None,
) -> RunResult:
    """Open the scenario's connection, run its controller there in the real-time loop, close it
    (``wrap``: a test's fault injection around the controller; ``live``: a live view)."""
    with open_connection(scenario) as connection:
        return run_on_robot(scenario, connection, loop_settings(scenario.connection), wrap, live)
