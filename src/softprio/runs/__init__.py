"""Runs: recording, metrics, figures and the episode loop."""

from softprio.runs.recorder import Recorder, load_run, save_run
from softprio.runs.runner import RunResult, run_episode, write_run

__all__ = ["Recorder", "RunResult", "load_run", "run_episode", "save_run", "write_run"]
