"""What the controller knows of the world at one tick: measured targets and obstacles.

All positions are in the robot's world frame [m], velocities [m/s]. The controller never
sees the true world, only a :class:`Scene` produced by the sensor model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Scene:
    """Positions and velocities of named points, as measured at one tick.

    ``targets`` and ``obstacles`` map a name to a (position, velocity) pair of (3,) arrays.
    """

    targets: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    obstacles: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    #: True for a scene made by :meth:`frozen`: read-only mappings and arrays, so a consumer
    #: may take the same object for the same content (a static world hands one to every tick).
    read_only: bool = field(default=False, compare=False)

    def frozen(self) -> Scene:
        """A read-only copy: mappings and arrays that raise on any change."""
        from types import MappingProxyType

        def freeze(group: dict) -> MappingProxyType:
            out = {}
            for name, (p, v) in group.items():
                p, v = np.array(p, dtype=float), np.array(v, dtype=float)
                p.setflags(write=False)
                v.setflags(write=False)
                out[name] = (p, v)
            return MappingProxyType(out)

        return Scene(freeze(self.targets), freeze(self.obstacles), read_only=True)  # type: ignore[arg-type]

    def check(self, targets: set[str], obstacles: set[str]) -> None:
        """Raise :class:`~softprio.errors.MeasurementError` naming the first target or obstacle
        among those given that the scene lacks, or whose position or velocity is not three
        numbers (NaN and inf are numbers here: :meth:`is_finite` tells those)."""
        from softprio.errors import MeasurementError

        for kind, names, group in (("target", targets, self.targets), ("obstacle", obstacles, self.obstacles)):
            for name in sorted(names):
                if name not in group:
                    raise MeasurementError(f"the measured scene lacks {kind} {name!r} (it has {sorted(group)})")
                try:
                    p, v = group[name]
                    p, v = np.asarray(p, dtype=float), np.asarray(v, dtype=float)
                except (TypeError, ValueError):
                    raise MeasurementError(f"{kind} {name!r}: expected (position, velocity), two sets of 3 numbers "
                                           f"[m], [m/s]; got {group[name]!r}") from None  # fmt: skip
                if p.shape != (3,) or v.shape != (3,):
                    raise MeasurementError(f"{kind} {name!r}: position and velocity must each be 3 numbers [m], "
                                           f"[m/s]; got shapes {p.shape} and {v.shape}")  # fmt: skip

    def with_targets(self, positions: dict[str, np.ndarray]) -> Scene:
        """A copy with these targets held at these positions [m], at rest."""
        targets = dict(self.targets)
        for name, p in positions.items():
            targets[name] = (np.asarray(p, dtype=float), np.zeros(3))
        return Scene(targets, dict(self.obstacles))

    def is_finite(self) -> bool:
        """True when every position and velocity is finite."""
        arrays = [a for group in (self.targets, self.obstacles) for pair in group.values() for a in pair]
        return not arrays or bool(np.isfinite(np.concatenate(arrays)).all())

    def copy(self) -> Scene:
        """A deep copy (arrays copied)."""
        return Scene(
            {k: (p.copy(), v.copy()) for k, (p, v) in self.targets.items()},
            {k: (p.copy(), v.copy()) for k, (p, v) in self.obstacles.items()},
        )
