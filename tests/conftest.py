"""Shared fixtures: robots are loaded once per session (URDF parsing takes ~0.5 s)."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from softprio.robot import Robot


@pytest.fixture(scope="session")
def ur5_model() -> Robot:
    return Robot.from_name("ur5")


@pytest.fixture
def ur5(ur5_model: Robot) -> Robot:
    """A fresh Robot around the session's model (its own data and tracked frames)."""
    return Robot(ur5_model.model, "ur5")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
