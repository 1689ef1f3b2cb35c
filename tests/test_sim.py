"""Plant integration, world motions and the sensor model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from softprio import fileio
from softprio.fileio import atomic_write_text
from softprio.runs.recorder import load_run, save_run
from softprio.sim import (
    CircularMotion,
    KinematicPlant,
    LinearMotion,
    Obstacle,
    RandomWaypointMotion,
    SceneSensor,
    StaticMotion,
    World,
)


def test_plant_is_exact_for_constant_acceleration() -> None:
    plant = KinematicPlant(np.zeros(2), np.array([1.0, -1.0]), 0.01, "acceleration")
    a = np.array([2.0, 3.0])
    for _ in range(100):
        plant.step(a)
    np.testing.assert_allclose(plant.q, np.array([1.0, -1.0]) * 1.0 + 0.5 * a * 1.0, atol=1e-12)
    np.testing.assert_allclose(plant.v, np.array([1.0, -1.0]) + a, atol=1e-12)


@pytest.mark.parametrize(
    "motion",
    [
        LinearMotion([0.1, 0.2, 0.3], [0.5, -0.2, 0.1]),
        CircularMotion([0.4, 0.0, 0.3], 0.1, 1.3, normal=[0.2, 0.3, 1.0], phase=0.4),
        RandomWaypointMotion([0.5, 0.0, 0.0], [0.2, -0.3, 0.0], [0.7, 0.3, 0.0], 0.3, seed=3, pause=0.2),
    ],
    ids=["linear", "circular", "random_walk"],
)
def test_motion_velocity_is_derivative_of_position(motion) -> None:
    h = 1e-6
    for t in np.linspace(0.05, 9.5, 37):
        p_plus, _ = motion.state(t + h)
        p_minus, _ = motion.state(t - h)
        _, v = motion.state(t)
        if not np.allclose(motion.state(t - h)[1], motion.state(t + h)[1]):
            continue  # a random-walk corner: the velocity is discontinuous there
        np.testing.assert_allclose(v, (p_plus - p_minus) / (2 * h), atol=1e-5)


def test_circular_motion_stays_on_its_circle() -> None:
    m = CircularMotion([0.4, 0.0, 0.3], 0.1, 2.0, normal=[0.0, 0.0, 1.0])
    for t in np.linspace(0, 5, 11):
        p, _ = m.state(t)
        assert np.linalg.norm(p - m.center) == pytest.approx(0.1)
        assert p[2] == pytest.approx(0.3)


def test_random_walk_is_bounded_deterministic_and_query_order_free() -> None:
    args = ([0.5, 0.0, 0.1], [0.2, -0.3, 0.1], [0.7, 0.3, 0.1], 0.4)
    a, b = RandomWaypointMotion(*args, seed=11), RandomWaypointMotion(*args, seed=11)
    times = np.linspace(0, 30, 301)
    pa = np.array([a.state(t)[0] for t in times])
    pb = np.array([b.state(t)[0] for t in times[::-1]])[::-1]
    np.testing.assert_array_equal(pa, pb)
    assert np.all(pa >= np.array(args[1]) - 1e-12) and np.all(pa <= np.array(args[2]) + 1e-12)
    speeds = [np.linalg.norm(a.state(t)[1]) for t in times]
    assert max(speeds) == pytest.approx(0.4)
    c = RandomWaypointMotion(*args, seed=12)
    assert not np.allclose(pa, [c.state(t)[0] for t in times])


def test_random_walk_rejects_start_outside_box() -> None:
    with pytest.raises(ValueError, match="low ≤ start ≤ high"):
        RandomWaypointMotion([1.0, 0, 0], [0, 0, 0], [0.5, 0.5, 0.5], 0.1, seed=0)


def _world() -> World:
    return World(
        {"goal": LinearMotion([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])},
        {"ball": Obstacle(StaticMotion([0.3, 0.0, 0.2]), 0.05)},
    )


def test_ideal_sensor_sees_truth() -> None:
    sensor = SceneSensor(_world())
    scene = sensor.measure(0.37)
    np.testing.assert_allclose(scene.targets["goal"][0], [0.37, 0.0, 0.0])
    np.testing.assert_allclose(scene.targets["goal"][1], [1.0, 0.0, 0.0])


def test_sensor_rate_and_latency() -> None:
    """30 Hz samples, visible 0.05 s later; the velocity comes from the last two samples."""
    sensor = SceneSensor(_world(), rate=30.0, latency=0.05)
    dt = 0.001
    for k in range(1000):
        t = k * dt
        scene = sensor.measure(t)
        if t < 0.05 + 1 / 30:
            continue
        sample_time = np.floor((t - 0.05) * 30 + 1e-9) / 30  # last sample visible at t
        np.testing.assert_allclose(scene.targets["goal"][0][0], sample_time, atol=1e-9)
        np.testing.assert_allclose(scene.targets["goal"][1], [1.0, 0.0, 0.0], atol=1e-6)


def test_sensor_noise_statistics() -> None:
    sensor = SceneSensor(_world(), noise_std=0.01, seed=5)
    errors = np.array([sensor.measure(k * 0.01).obstacles["ball"][0] - [0.3, 0.0, 0.2] for k in range(4000)])
    assert np.abs(errors.mean(axis=0)).max() < 1e-3
    np.testing.assert_allclose(errors.std(axis=0), 0.01, rtol=0.05)


def test_run_file_roundtrip(tmp_path: Path) -> None:
    arrays = {"t": np.arange(5.0), "q": np.ones((5, 6))}
    save_run(tmp_path / "run.npz", arrays, {"tasks": ["a"]})
    back, meta = load_run(tmp_path / "run.npz")
    np.testing.assert_array_equal(back["q"], arrays["q"])
    assert meta == {"tasks": ["a"]}


def test_interrupted_write_leaves_old_file_and_no_partial(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "summary.json"
    atomic_write_text(target, "old")

    def crash(*_: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(fileio.os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(target, "new" * 1000)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
