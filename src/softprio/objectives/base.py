"""Global functions g(q, t) of the paper's eq. 10-11, usable as objectives or constraints.

Each returns its value, ∂g/∂q (nv,) and ∂g/∂t at the robot's current kinematics and the
measured scene. :meth:`GlobalFunction.error` is the non-negative quantity reported in runs
(distance [m] for positions, g + 1 for axis alignment) whatever form g takes.
"""

from __future__ import annotations

from abc import ABC
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from softprio.encoding import CompiledForm, Slots, reference_arguments
from softprio.params import LiveParameters
from softprio.robot import Robot
from softprio.scene import Scene

#: Kinds of global function that measure a distance to an obstacle (drawn against the safety distance).
CLEARANCE_KINDS = ("clearance", "segment_clearance", "collision_clearance", "self_collision")


class Evaluation(NamedTuple):
    """g, ∂g/∂q (nv,) and ∂g/∂t of a global function at one tick, and ``tightening`` ≥ 0 (units
    of g): how much more a constraint on it must keep this tick (a collision clearance's
    speed-dependent separation); the constraint then enforces g ≤ b − inflation − tightening
    while its margin is still reported against b."""

    value: float
    gradient: np.ndarray
    rate: float
    tightening: float = 0.0


class GlobalFunction(ABC):
    """A scalar function of the configuration and of time (through the scene)."""

    name: str
    #: Short type tag used in run files (``target_distance``, ``axis_alignment``, ...).
    kind: str = "function"
    #: The smallest value g can take, reached at the goal; None for functions without one
    #: (clearances), which are not goals (used by the sliding descent column, softprio.safety).
    lowest: float | None = None

    def bind(self, robot: Robot, scene: Scene) -> None:  # noqa: B027 - optional hook
        """Resolve frame and object names once, before the first tick."""

    def compiled_form(self, slots: Slots) -> CompiledForm | None:
        """This function in the compiled tick (:mod:`softprio.encoding`), or None: it is then
        evaluated in Python each tick (its value, gradient and rate fed to the kernel)."""
        return None

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        """g, ∂g/∂q, ∂g/∂t at the current kinematics (a function defined by its compiled
        ``value`` alone gets them from it)."""
        return Evaluation(*self._from_value(robot, scene)[:3])

    def error(self, robot: Robot, scene: Scene) -> float:
        """The reported error (≥ 0, 0 when the function is at its goal)."""
        return self._from_value(robot, scene)[3]

    def _from_value(self, robot: Robot, scene: Scene) -> tuple[float, np.ndarray, float, float]:
        """(g, ∂g/∂q, ∂g/∂t, error) from the class's compiled ``value`` (softprio.encoding)."""
        value = getattr(type(self), "value", None)
        if value is None:
            raise NotImplementedError(f"function class {type(self).__name__}: define evaluate() and error(), or value")
        form, ints, q, v, (pos, rot, jac, vel), _, tgt, obs = reference_arguments(self, robot, scene)
        grad = np.zeros(robot.nv)
        g, rate, err = value(q, v, pos, rot, jac, vel, tgt, obs, ints, np.asarray(form.floats, dtype=float), grad)
        return float(g), grad, float(rate), float(err)

    def values_from_positions(self, positions: np.ndarray, obstacles: dict[str, np.ndarray]) -> np.ndarray | None:
        """g at many states at once (T,), from the tracked frames' positions (T, n_tracked, 3)
        [m] (:meth:`Robot.tracked_positions`) and the obstacles' centres (name → (T, 3)) [m];
        None when g needs more than those (it is then evaluated state by state)."""
        return None

    def evaluate_above(self, robot: Robot, scene: Scene, floor: float) -> Evaluation:
        """As :meth:`evaluate`, for a constraint row that is out of the QP while g + tightening
        < ``floor``: a function that can cheaply prove it may then return an over-estimate of g
        (still below) with zero gradient and rate instead of the exact value. By default, exact."""
        return self.evaluate(robot, scene)


@dataclass
class Objective(LiveParameters):
    """An objective term ε·g of eq. 10 (``weight`` is ε; live, :mod:`softprio.params`).

    ``tolerance`` τ ≥ 0 (units of g) shapes the term like a Huber loss in its excess
    e = g − g* over the lowest value: e²/(2τ) below τ, e − τ/2 above. Its slope, and so its
    pull in the weight QP, fades linearly to 0 over the last τ instead of staying full up to
    the goal: at a constraint boundary a term already within τ stops trading the other
    objectives away for its last bit of error. 0 (the default, the paper) leaves g as it is;
    a function without a lowest value (no goal) ignores τ.
    """

    _non_negative = ("weight", "tolerance")

    function: GlobalFunction
    weight: float = 1.0
    tolerance: float = 0.0

    def __post_init__(self) -> None:
        for name in ("weight", "tolerance"):
            x = getattr(self, name)
            if not (np.isfinite(x) and x >= 0):
                raise ValueError(f"objective {self.function.name!r}: {name} must be finite and ≥ 0, got {x}")

    def shaped(self, value: float) -> tuple[float, float]:
        """(slope, excess): the factor on ∂g/∂q and ∂g/∂t, and the shaped excess over g*
        (g − g* when unshaped); (1, g) for a function without a lowest value."""
        lowest, tau = self.function.lowest, self.tolerance
        if lowest is None:
            return 1.0, value
        excess = value - lowest
        if tau <= 0.0:
            return 1.0, excess
        if excess < tau:
            return max(excess, 0.0) / tau, 0.5 * excess * excess / tau
        return 1.0, excess - 0.5 * tau

    def cost(self, value: float) -> float:
        """ε times the shaped g (g itself when unshaped), as a forecast scores a state."""
        if self.tolerance <= 0.0 or self.function.lowest is None:
            return self.weight * value
        return self.weight * (self.function.lowest + self.shaped(value)[1])


@dataclass
class Constraint(LiveParameters):
    """A constraint g ≤ b (``inequality``) or g = b (``equality``) enforced through
    ġ ≤ −k (g − b_c) (eq. 11), with ``gain`` k [1/s]. Bound, gain and inflation are live
    (:mod:`softprio.params`); for clearances :attr:`safety_distance` = −b [m].

    ``inflation`` ≥ 0 (units of g) tightens what the controller enforces, b_c = b − inflation,
    to absorb sensing errors (noise, latency, sampling), while margins are still reported
    against b itself. 0 = the paper.
    """

    function: GlobalFunction
    bound: float
    gain: float
    kind: Literal["inequality", "equality"] = "inequality"
    inflation: float = 0.0
    #: Enforced margin above which the row is left out of the QP (no bound), in g's units
    #: [m for clearances]; None = always in. See :func:`safe_activation` for a sound value.
    activation: float | None = None

    _positive = ("gain",)
    #: Applied by a compiled controller without re-encoding (one packed slot each): the inflation
    #: a real-time loop or a camera's blind policy changes while the arm moves.
    _in_place = ("inflation",)
    _finite = ("bound",)
    _non_negative = ("inflation",)

    @property
    def safety_distance(self) -> float:
        """d = −b [m] of a clearance constraint g = −distance ≤ −d (from the obstacle's centre
        to the point, or to the capsule's surface for a segment clearance; the obstacle's
        radius does not count)."""
        self._require_clearance()
        return -self.bound

    @safety_distance.setter
    def safety_distance(self, d: float) -> None:
        self._require_clearance()
        if not (np.isfinite(d) and d > 0):
            raise ValueError(f"constraint {self.function.name!r}: safety_distance must be finite and > 0, got {d}")
        self.bound = -float(d)

    def _require_clearance(self) -> None:
        if self.function.kind not in CLEARANCE_KINDS or self.kind != "inequality":
            raise AttributeError(
                f"constraint {self.function.name!r} ({self.function.kind}, {self.kind}) has no safety distance; "
                "set its bound"
            )

    @property
    def enforced_bound(self) -> float:
        """b_c = b − inflation, the bound the controller works to."""
        return self.bound - self.inflation

    def __post_init__(self) -> None:
        if self.kind not in ("inequality", "equality"):
            raise ValueError(f"constraint {self.function.name!r}: kind must be inequality or equality")
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise ValueError(f"constraint {self.function.name!r}: gain must be finite and > 0, got {self.gain}")
        if not (np.isfinite(self.bound) and np.isfinite(self.inflation)):
            raise ValueError(f"constraint {self.function.name!r}: bound and inflation must be finite")
        if self.inflation < 0 or (self.inflation > 0 and self.kind == "equality"):
            raise ValueError(f"constraint {self.function.name!r}: inflation must be ≥ 0, and 0 for equalities")
        if self.activation is not None and not (
            np.isfinite(self.activation) and self.activation > 0 and self.kind == "inequality"
        ):
            raise ValueError(f"constraint {self.function.name!r}: activation must be finite and > 0 (inequalities)")

    @property
    def floor(self) -> float:
        """The value of g below which the row is out of the QP: b_c − activation (−∞ without one)."""
        return -np.inf if self.activation is None else self.enforced_bound - self.activation

    def active(self, value: float, tightening: float = 0.0) -> bool:
        """Whether the row enters the QP at g = ``value`` (g + tightening ≥ :attr:`floor`)."""
        return value + tightening >= self.floor

    def evaluate(self, robot: Robot, scene: Scene) -> Evaluation:
        """The function's evaluation as this row needs it (exact within the activation margin;
        see :meth:`GlobalFunction.evaluate_above`)."""
        if self.activation is None:
            return self.function.evaluate(robot, scene)
        return self.function.evaluate_above(robot, scene, self.floor)

    def margin(self, value: float) -> float:
        """b − g for an inequality (negative when violated); −|g − b| for an equality."""
        if self.kind == "inequality":
            return self.bound - value
        return -abs(value - self.bound)


def safe_activation(gain: float, speed: float, dt: float) -> float:
    """An activation margin [m] that cannot leave out a row that would bind, for points that
    approach an obstacle at ≤ ``speed`` [m/s]: the row keeps the predicted approach speed
    below k·m (m = d − d_s, the enforced margin), so while m > v/k it cannot bind, and within
    one tick of Δt [s] m falls by at most v Δt; a row left out at m > v/k + v Δt is back in
    before m reaches v/k.

        activation = v / k + v Δt
    """
    if not (speed > 0 and gain > 0 and dt > 0):
        raise ValueError("speed, gain and dt must be > 0")
    return speed / gain + speed * dt
