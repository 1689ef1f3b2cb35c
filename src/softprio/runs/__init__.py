"""Runs: recording, metrics, figures, the episode loop, its post-run checks and its output."""

from softprio.runs.checks import closest_mesh_distances, margins_between_ticks, mesh_distances
from softprio.runs.output import RunResult, write_run
from softprio.runs.recorder import Recorder, load_run, save_run
from softprio.runs.runner import run_episode

__all__ = [
    "Recorder",
    "RunResult",
    "closest_mesh_distances",
    "load_run",
    "margins_between_ticks",
    "mesh_distances",
    "run_episode",
    "save_run",
    "write_run",
]
