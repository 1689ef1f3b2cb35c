"""The true world: targets and spherical obstacles moving over time (world frame, m, s)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from softprio.geometry import Shape
from softprio.scene import Scene


class Motion(ABC):
    """Position [m] and velocity [m/s] of a point as functions of time t [s] ≥ 0."""

    @abstractmethod
    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) at time t."""

    def positions(self, ts: np.ndarray) -> np.ndarray:
        """Positions [m] (T, 3) at the times ``ts`` [s] (non-decreasing), as :meth:`state` gives them."""
        return np.array([self.state(float(t))[0] for t in ts]).reshape(-1, 3)


class StaticMotion(Motion):
    """A point at rest. Its position is read-only (a world hands the same arrays to every tick)."""

    def __init__(self, position: np.ndarray | list[float]) -> None:
        self._position = np.array(position, dtype=float).reshape(3)
        self._position.setflags(write=False)

    @property
    def position(self) -> np.ndarray:
        """The position [m] (read-only; make a new StaticMotion to move the point)."""
        return self._position

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return self._position.copy(), np.zeros(3)

    def positions(self, ts: np.ndarray) -> np.ndarray:
        return np.tile(self.position, (len(ts), 1))


class LinearMotion(Motion):
    """p(t) = p₀ + v t."""

    def __init__(self, position: np.ndarray | list[float], velocity: np.ndarray | list[float]) -> None:
        self.position = np.asarray(position, dtype=float).reshape(3)
        self.velocity = np.asarray(velocity, dtype=float).reshape(3)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return self.position + self.velocity * t, self.velocity.copy()

    def positions(self, ts: np.ndarray) -> np.ndarray:
        return self.position + self.velocity * np.asarray(ts, dtype=float)[:, None]


class CircularMotion(Motion):
    """A circle of ``radius`` [m] about ``center`` in the plane normal to ``normal``, at
    angular rate ``rate`` [rad/s], starting at ``phase`` [rad]."""

    def __init__(
        self,
        center: np.ndarray | list[float],
        radius: float,
        rate: float,
        normal: np.ndarray | list[float] = (0.0, 0.0, 1.0),
        phase: float = 0.0,
    ) -> None:
        self.center = np.asarray(center, dtype=float).reshape(3)
        n = np.asarray(normal, dtype=float).reshape(3)
        length = float(np.linalg.norm(n))
        if not (np.isfinite(length) and length > 1e-12):
            raise ValueError(f"circular motion: normal {n.tolist()} has no direction; give a nonzero vector")
        n = n / length
        helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        self._u = np.cross(n, helper)
        self._u /= np.linalg.norm(self._u)
        self._w = np.cross(n, self._u)
        self.radius, self.rate, self.phase = float(radius), float(rate), float(phase)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        th = self.phase + self.rate * t
        c, s = np.cos(th), np.sin(th)
        p = self.center + self.radius * (c * self._u + s * self._w)
        v = self.radius * self.rate * (-s * self._u + c * self._w)
        return p, v

    def positions(self, ts: np.ndarray) -> np.ndarray:
        th = self.phase + self.rate * np.asarray(ts, dtype=float)[:, None]
        return self.center + self.radius * (np.cos(th) * self._u + np.sin(th) * self._w)


class RandomWaypointMotion(Motion):
    """A bounded random walk, like an AGV roaming a floor area: straight segments at
    ``speed`` [m/s] between waypoints drawn uniformly in the box [low, high] (m), pausing
    ``pause`` s at each. Deterministic for a ``seed``; any t can be queried."""

    def __init__(
        self,
        start: np.ndarray | list[float],
        low: np.ndarray | list[float],
        high: np.ndarray | list[float],
        speed: float,
        seed: int,
        pause: float = 0.0,
    ) -> None:
        self.low = np.asarray(low, dtype=float).reshape(3)
        self.high = np.asarray(high, dtype=float).reshape(3)
        start_p = np.asarray(start, dtype=float).reshape(3)
        if np.any(self.high < self.low) or np.any(start_p < self.low) or np.any(start_p > self.high):
            raise ValueError("random walk: need low ≤ start ≤ high component-wise")
        if not speed > 0:
            raise ValueError("random walk: speed must be > 0 m/s")
        self.speed, self.pause = float(speed), float(pause)
        self._rng = np.random.default_rng(seed)
        self._times = [0.0]
        self._points = [start_p]

    def _extend(self, t: float) -> None:
        while self._times[-1] <= t:
            p0 = self._points[-1]
            p1 = self._rng.uniform(self.low, self.high)
            travel = float(np.linalg.norm(p1 - p0)) / self.speed
            if self.pause > 0:
                self._times.append(self._times[-1] + self.pause)
                self._points.append(p0)
            self._times.append(self._times[-1] + max(travel, 1e-6))
            self._points.append(p1)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        self._extend(t)
        k = int(np.searchsorted(self._times, t, side="right")) - 1
        t0, t1 = self._times[k], self._times[k + 1]
        p0, p1 = self._points[k], self._points[k + 1]
        v = (p1 - p0) / (t1 - t0)
        return p0 + v * (t - t0), v


@dataclass
class Obstacle:
    """An obstacle: centre motion, physical radius [m] and shape (default a sphere of that
    radius), for drawing, physics and collision constraints. Point clearances
    (``clearance``, ``segment_clearance``) measure their safety distance from the centre;
    ``collision_clearance`` from where its required ``measure_from`` says: ``surface`` (the shape)
    or ``centre``."""

    motion: Motion
    radius: float = 0.0
    shape: Shape | None = None

    @property
    def geometry(self) -> Shape:
        """The obstacle's shape (a sphere of ``radius`` when none was given)."""
        return self.shape if self.shape is not None else Shape("sphere", self.radius)


@dataclass
class World:
    """Named targets and obstacles."""

    targets: dict[str, Motion] = field(default_factory=dict)
    obstacles: dict[str, Obstacle] = field(default_factory=dict)

    def trajectories(self, ts: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The true positions [m] of every target and obstacle at the times ``ts`` [s]
        (non-decreasing): (targets, obstacles), each name → (T, 3)."""
        ts = np.asarray(ts, dtype=float)
        return (
            {k: m.positions(ts) for k, m in self.targets.items()},
            {k: o.motion.positions(ts) for k, o in self.obstacles.items()},
        )

    def check_motions(self, duration: float, dt: float) -> None:
        """Raise :class:`~softprio.errors.ScenarioError` naming the first target or obstacle whose
        position or speed over ``[0, duration]`` is not finite (a motion no object can have):
        nothing would be safe to compute from it."""
        from softprio.errors import ScenarioError

        ts = np.arange(round(duration / dt) + 1) * dt
        targets, obstacles = self.trajectories(ts)
        for kind, group in (("target", targets), ("obstacle", obstacles)):
            for name, p in group.items():
                with np.errstate(over="ignore", invalid="ignore"):
                    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt if len(p) > 1 else np.zeros(0)
                bad = ~np.isfinite(p).all(axis=1)
                bad[1:] |= ~np.isfinite(speed)
                if bad.any():
                    k = int(np.argmax(bad))
                    raise ScenarioError(f"world.{kind}s.{name}: its motion is not finite from t = {ts[k]:.3f} s "
                                        "(a position or speed that overflows); give it one an object can "
                                        "have")  # fmt: skip

    def scene(self, t: float) -> Scene:
        """The true scene at time t (a new, mutable Scene)."""
        return Scene(
            {k: m.state(t) for k, m in self.targets.items()},
            {k: o.motion.state(t) for k, o in self.obstacles.items()},
        )

    def shared_scene(self, t: float) -> Scene:
        """The true scene at time t, read-only (:meth:`Scene.frozen`). Where every motion is
        static it is the same object at every t, built once and rebuilt only when a motion is
        replaced: a loop that reads the scene each tick allocates nothing (copy() it to edit)."""
        static = self.__dict__.get("_static")
        if static is not None:
            targets, obstacles, motions, scene = static
            if targets == tuple(self.targets.values()) and obstacles == tuple(self.obstacles.values()):
                for o, m in zip(obstacles, motions):  # noqa: B905 - same length by the test above
                    if o.motion is not m:
                        break
                else:
                    return scene
        scene = self.scene(t).frozen()
        motions = tuple(o.motion for o in self.obstacles.values())
        if all(type(m) is StaticMotion for m in (*self.targets.values(), *motions)):
            self.__dict__["_static"] = (tuple(self.targets.values()), tuple(self.obstacles.values()), motions, scene)
        return scene
