"""Live parameters: gains, references, weights and bounds that may change between ticks.

Tasks, objectives, constraints and the QP tuner keep their parameters as plain attributes
(``task.kp = 40``, ``posture.reference = q_ref``, ``objective.weight = 0.2``,
``constraint.safety_distance = 0.12``). Each compiled controller watches the objects it
encoded (:meth:`LiveParameters.watch`): assigning a public attribute of one of them marks
that controller's :class:`Changed` flag, and the controller re-encodes before its next tick,
so both paths always run the same parameters and other controllers are not disturbed (a
refresh costs about a millisecond, see ``softprio bench tick``). Arrays are stored as read-only
copies: an in-place edit (``posture.reference[2] = 0.1``) would bypass the counter, so it
raises NumPy's "assignment destination is read-only" instead of being silently ignored;
assign a new array instead.
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np


class Changed:
    """A controller's flag: ``value`` is set when a public parameter of an object it watches is
    assigned; an assignment the controller can apply in place (an attribute the owner lists in
    ``_in_place``, a constraint's inflation) only adds the owner to ``in_place``."""

    __slots__ = ("__weakref__", "in_place", "value")

    def __init__(self) -> None:
        self.value = False
        self.in_place: list = []

    def mark(self, owner: object, name: str) -> None:
        if name in getattr(owner, "_in_place", ()):
            self.in_place.append(owner)
        else:
            self.value = True


def frozen_copy(value: np.ndarray) -> np.ndarray:
    """A read-only copy of ``value``."""
    out = np.array(value, copy=True)
    out.setflags(write=False)
    return out


def _check(owner: str, name: str, x: float, non_negative: bool, positive: bool) -> None:
    if np.isfinite(x) and (x >= 0 or not non_negative) and (x > 0 or not positive):
        return
    rule = " and ≥ 0" if non_negative else " and > 0" if positive else ""
    raise ValueError(f"{owner}.{name} must be finite{rule}, got {x!r}")


def _rotation(owner: str, name: str, value: Any) -> np.ndarray:
    rot = np.asarray(value, dtype=float)
    if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
        raise ValueError(f"{owner}.{name} must be a 3×3 rotation matrix")
    return rot


class LiveParameters:
    """Mixin: public attribute assignments mark the watching controllers' flags; arrays are frozen.

    Scalars named in ``_non_negative`` / ``_positive`` / ``_finite`` are checked on every
    assignment (finite and ≥ 0 / > 0 / finite), so a bad live value raises at once, naming
    the attribute, instead of reaching a tick."""

    _non_negative: tuple[str, ...] = ()
    _positive: tuple[str, ...] = ()
    _finite: tuple[str, ...] = ()
    #: Attributes that must be 3×3 rotation matrices (checked on every assignment).
    _rotations: tuple[str, ...] = ()

    def watch(self, flag: Changed) -> None:
        """Set ``flag`` on every later public assignment (held weakly: a dropped controller's
        flag goes away with it)."""
        watchers = self.__dict__.get("_watchers")
        if watchers is None:
            watchers = weakref.WeakSet()
            object.__setattr__(self, "_watchers", watchers)
        watchers.add(flag)

    def __setattr__(self, name: str, value: Any) -> None:
        if not name.startswith("_"):
            for flag in self.__dict__.get("_watchers", ()):
                flag.mark(self, name)
            if name in self._rotations:
                value = _rotation(type(self).__name__, name, value)
            if isinstance(value, np.ndarray):
                value = frozen_copy(value)
            elif name in self._non_negative or name in self._positive or name in self._finite:
                _check(type(self).__name__, name, float(value), name in self._non_negative, name in self._positive)
        object.__setattr__(self, name, value)
