"""Scenario files: schema, loading with named errors, built-ins, and building an episode."""

from softprio.scenario.build import Episode, build_episode
from softprio.scenario.load import builtin_names, dump, load_scenario, validate
from softprio.scenario.schema import Scenario

__all__ = ["Episode", "Scenario", "build_episode", "builtin_names", "dump", "load_scenario", "validate"]
