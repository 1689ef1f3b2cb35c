"""What the controller does about what the camera has not seen lately.

Per bound obstacle, with its sighting ``age`` [s]:

- older than ``hold_age``: every inequality on it keeps ``max_speed × age`` more clearance (age
  rounded up to ``step``, so the compiled tick is re-encoded once per step, not every tick): the
  obstacle may have come that much closer unseen;
- older than ``stop_age``: the arm holds until the obstacle is seen again. ``hold: retreat``
  (default): every target is put where the frame chasing it is, so the arm comes to rest under
  its own task gains, while the inflated clearance rows stay in force and push it away from
  where the unseen obstacle may have come. ``hold: brake``: a dead stop, braking to rest within
  the acceleration limits whatever the rows say. A dead stop lets an obstacle that keeps moving
  drive into the resting arm (measured on ``paper-dynamic-obstacle-camera``: 49 mm inside the
  safety distance), which is why it is not the default.

Per bound target older than ``target_stop_age``: the approach stops — the target is put where
the frame chasing it (its position or pose task's) is when the stop begins, so the arm comes to
rest under its own task gains while still keeping clear of what it sees; a target no position
task chases is held at its last estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softprio.perception.tracker import MarkerBinding


@dataclass(frozen=True)
class BlindPolicy:
    """Ages [s] at which an unseen obstacle's clearance grows (``hold_age``), the arm holds
    (``stop_age``, in the ``hold`` mode ``retreat`` or ``brake``) and an unseen target stops the
    approach (``target_stop_age``); ``step`` [s] is how finely the inflation follows the age."""

    hold_age: float = 0.1
    stop_age: float = 0.5
    target_stop_age: float = 0.5
    step: float = 0.01
    hold: str = "retreat"
    lead: bool = True

    def __post_init__(self) -> None:
        if not (0 < self.hold_age <= self.stop_age) or not self.target_stop_age > 0 or not self.step > 0:
            raise ValueError("camera blind policy: need 0 < hold_age ≤ stop_age, target_stop_age > 0 and step > 0 s")
        if self.hold not in ("retreat", "brake"):
            raise ValueError(f"camera blind policy: hold must be 'retreat' or 'brake', got {self.hold!r}")


class BlindGuard:
    """Applies a :class:`BlindPolicy` to a controller's constraints and scene, and counts it.

    Args:
        constraints: the controller's constraints (an inequality whose function has an
            ``obstacle`` attribute is that obstacle's).
        bindings: the camera's markers.
        chasers: per target name, the robot frame whose task chases it (None: none does).
        policy: the ages.
    """

    def __init__(self, constraints, bindings: list[MarkerBinding], chasers: dict[str, str | None],
                 policy: BlindPolicy) -> None:  # fmt: skip
        self.policy = policy
        self.obstacles = {b.name: b.max_speed for b in bindings if b.kind == "obstacle"}
        self.targets = [b.name for b in bindings if b.kind == "target"]
        self.rows = {name: [(c, c.inflation) for c in constraints
                            if c.kind == "inequality" and getattr(c.function, "obstacle", None) == name]
                     for name in self.obstacles}  # fmt: skip
        self.chasers = chasers
        self.extra = {name: 0.0 for name in self.obstacles}
        self.stopped: dict[str, np.ndarray] = {}
        self.counts = {"inflation_changes": 0, "hold_ticks": 0, "holds": 0, "approach_stopped_ticks": 0,
                       "approach_stops": 0}  # fmt: skip
        self.max_inflation = 0.0
        self.holding = False

    def update(self, ages: dict[str, float]) -> bool:
        """Set each obstacle row's inflation from the ages [s]; True while the arm must hold."""
        p = self.policy
        hold = False
        for name, speed in self.obstacles.items():
            age = ages.get(name, 0.0)
            extra = speed * math.ceil(age / p.step - 1e-9) * p.step if age > p.hold_age else 0.0
            hold |= age > p.stop_age
            if extra != self.extra[name]:
                self.extra[name] = extra
                self.counts["inflation_changes"] += 1
                self.max_inflation = max(self.max_inflation, extra)
                for c, base in self.rows[name]:
                    # The growth's rate, fed forward through the row's gain: ġ ≤ −k (g − b + i) − di/dt
                    # is the same row with i + (di/dt)/k, so the barrier keeps the grown clearance
                    # instead of trailing it by max_speed / k.
                    c.inflation = base + extra + (speed / c.gain if extra > 0 and self.policy.lead else 0.0)
        if hold:
            self.counts["hold_ticks"] += 1
            self.counts["holds"] += not self.holding
        self.holding = hold
        return hold

    def stop_targets(self, scene, ages: dict[str, float], frame_position, hold: bool = False) -> None:
        """Put each target unseen for longer than ``target_stop_age`` — every target while the
        arm holds in ``retreat`` mode — where its chasing frame was when the stop began
        (``frame_position(frame)`` gives a frame's position [m] now)."""
        for name in list(scene.targets):
            bound_stale = name in self.targets and ages.get(name, 0.0) > self.policy.target_stop_age
            if bound_stale or (hold and self.policy.hold == "retreat"):
                if name not in self.stopped:
                    frame = self.chasers.get(name)
                    held = scene.targets[name][0] if frame is None else frame_position(frame)
                    self.stopped[name] = np.array(held, dtype=float)
                    self.counts["approach_stops"] += bound_stale
                scene.targets[name] = (self.stopped[name].copy(), np.zeros(3))
                self.counts["approach_stopped_ticks"] += bound_stale
            else:
                self.stopped.pop(name, None)

    def summary(self) -> dict:
        return {**self.counts, "max_inflation_m": self.max_inflation}
