"""The real-time loop: a scenario's controller driving a robot connection at a fixed rate, with
deadlines, plausibility checks and a safe stop (:func:`run_on_robot`)."""

from softprio.realtime.guard import FAULTS, Plausibility
from softprio.realtime.loop import LoopSettings, run_on_robot
from softprio.realtime.session import open_connection, run_connected

__all__ = ["FAULTS", "LoopSettings", "Plausibility", "open_connection", "run_connected", "run_on_robot"]
