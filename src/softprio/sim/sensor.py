"""Sensor model of the scene: sampling rate, Gaussian noise and latency."""

from __future__ import annotations

from collections import deque

import numpy as np

from softprio.scene import Scene
from softprio.sim.world import World


def line_fit(times: np.ndarray, positions: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(position at t, velocity) of the least-squares line through ``positions`` (N, 3) [m]
    sampled at ``times`` (N,) [s], N ≥ 2 distinct times: the latency-compensating estimate."""
    tc = times - times.mean()
    mean = positions.mean(axis=0)
    slope = tc @ (positions - mean) / float(tc @ tc)
    return mean + slope * (t - times.mean()), slope


class SceneSensor:
    """Measures the world's targets and obstacles like a camera.

    Samples are taken at ``rate`` Hz (every tick when None), each position gets i.i.d.
    Gaussian noise of ``noise_std`` [m] per axis, and a sample becomes visible ``latency``
    s after it was taken. The controller never sees true velocities unless the sensor is
    ideal (no rate, noise or latency), where it gets the true scene. Two estimators:

    - ``last`` (the paper's pipeline): the newest visible sample, its velocity by finite
      differences of the last two (zero until two exist);
    - ``linear_fit``: a least-squares line through the last ``window`` visible samples,
      giving a smoothed velocity and the position extrapolated to the current time, which
      compensates the latency and the sample's age.
    """

    def __init__(
        self,
        world: World,
        rate: float | None = None,
        noise_std: float = 0.0,
        latency: float = 0.0,
        seed: int = 0,
        estimator: str = "last",
        window: int = 6,
    ) -> None:
        if rate is not None and not rate > 0:
            raise ValueError(f"sensor rate must be > 0 Hz, got {rate}")
        if noise_std < 0 or latency < 0:
            raise ValueError("sensor noise_std and latency must be ≥ 0")
        if estimator not in ("last", "linear_fit") or window < 2:
            raise ValueError("sensor estimator must be 'last' or 'linear_fit', with window ≥ 2")
        self.estimator, self.window = estimator, int(window)
        self.world = world
        self.rate, self.noise_std, self.latency = rate, float(noise_std), float(latency)
        self._rng = np.random.default_rng(seed)
        self._samples: deque[tuple[float, Scene]] = deque()
        self._next_sample = 0.0
        self._visible: list[tuple[float, Scene]] = []

    @property
    def ideal(self) -> bool:
        """True when the sensor returns the true scene."""
        return self.rate is None and self.noise_std == 0.0 and self.latency == 0.0

    def age(self, t: float) -> float:
        """How old [s] the newest sample the controller sees is at time t (0 for an ideal
        sensor; call after :meth:`measure` for the same t)."""
        if self.ideal or not self._visible:
            return 0.0
        return max(0.0, t - self._visible[-1][0])

    def _sample(self, t: float) -> None:
        truth = self.world.scene(t)
        for group in (truth.targets, truth.obstacles):
            for name, (p, v) in group.items():
                noise = self._rng.normal(0.0, self.noise_std, 3) if self.noise_std > 0 else 0.0
                group[name] = (p + noise, v)
        self._samples.append((t, truth))

    def measure(self, t: float) -> Scene:
        """The scene as the controller sees it at time t [s] (t non-decreasing). An ideal
        sensor returns the world's read-only shared scene (:meth:`World.shared_scene`: one object
        for every t in a static world); copy() it to edit."""
        if self.ideal:
            return self.world.shared_scene(t)
        period = 0.0 if self.rate is None else 1.0 / self.rate
        while self._next_sample <= t + 1e-12:
            self._sample(self._next_sample)
            self._next_sample = self._next_sample + period if period > 0 else t + 1e-9
        while self._samples and self._samples[0][0] <= t - self.latency + 1e-12:
            self._visible.append(self._samples.popleft())
            del self._visible[: -max(2, self.window)]
        if not self._visible:
            # Nothing visible yet: the first sample, as if latency had already passed.
            self._visible.append(self._samples.popleft())
        if self.estimator == "linear_fit" and len(self._visible) >= 2:
            return self._fit(t)
        return self._estimate()

    def _fit(self, t: float) -> Scene:
        samples = self._visible[-self.window :]
        times = np.array([ts for ts, _ in samples])
        out = samples[-1][1].copy()
        for key in ("targets", "obstacles"):
            group = getattr(out, key)
            for name in group:
                ps = np.array([getattr(s, key)[name][0] for _, s in samples])
                group[name] = line_fit(times, ps, t)
        return out

    def _estimate(self) -> Scene:
        t1, s1 = self._visible[-1]
        out = s1.copy()
        if len(self._visible) >= 2:
            t0, s0 = self._visible[-2]
            for cur, prev in ((out.targets, s0.targets), (out.obstacles, s0.obstacles)):
                for name, (p, _) in cur.items():
                    cur[name] = (p, (p - prev[name][0]) / (t1 - t0))
        else:
            for group in (out.targets, out.obstacles):
                for name, (p, _) in group.items():
                    group[name] = (p, np.zeros(3))
        return out
