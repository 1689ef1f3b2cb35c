"""Collision geometry: obstacle shapes and the robot's URDF collision model, with coal distances.

Distances are between convex shapes, computed by coal (GJK/EPA) through Pinocchio's
``GeometryModel``: each mesh of the robot's collision model is replaced by its convex hull
(coal's qhull wrapper), which contains the mesh, so a clearance kept on the hull is kept on the
mesh. Obstacles are coal primitives placed at the measured centre with a fixed orientation.

Frames: everything in the robot's world frame [m]. A distance query returns the signed
distance d (negative in penetration), the witness point on the robot p_r, the one on the
obstacle p_o, and the unit normal n pointing from the obstacle to the robot, so that moving
p_r along n increases d.
"""

from __future__ import annotations

import fnmatch
import warnings
from dataclasses import dataclass
from typing import Literal, Protocol

import coal
import numpy as np
import pinocchio as pin
from numba import carray, farray, njit

from softprio.errors import UnknownFrameError
from softprio.inplace import as_float_pointer, read_placements


class PlacedRobot(Protocol):
    """What a :class:`CollisionModel` reads of its robot (a :class:`softprio.robot.Robot`): the
    Pinocchio model and data whose joint placements the tick's kinematics pass fills, the URDF
    collision model and a stamp that changes with every new state; a run's post-processing
    moves it through ``model.robot.update_placements``."""

    model: pin.Model
    data: pin.Data
    collision_model: pin.GeometryModel | None
    stamp: int

    def update_placements(self, q: np.ndarray, frames: bool = True) -> None: ...

#: coal reports −DBL_MAX when EPA fails on a deep penetration (a link hull through a thin
#: cylinder); such a query is replaced by the centre-to-centre estimate below, and counted.
EPA_FAILED = -1e3

#: Convergence tolerance of coal's GJK distance queries [m] (and of EPA in penetration).
GJK_TOLERANCE, EPA_TOLERANCE = 1e-11, 1e-9

ShapeType = Literal["sphere", "box", "capsule", "cylinder", "plane"]
SHAPES: tuple[str, ...] = ("sphere", "box", "capsule", "cylinder", "plane")
#: Broad-phase code of a robot geometry (bounded by a sphere); obstacles use their index in SHAPES.
ROBOT_BOUND = -1


@dataclass(frozen=True)
class Shape:
    """An obstacle's geometry in its own frame (centre at the origin, axis along local z).

    Attributes:
        type: ``sphere`` (radius), ``box`` (size: full extents x, y, z), ``capsule`` and
            ``cylinder`` (radius, length along z between the cap centres / the faces), ``plane``
            (the half-space z ≤ 0 of the obstacle's frame: its surface passes through the centre
            with normal local +z, and everything below it is inside).
        radius: [m].
        size: (3,) [m], boxes only.
        length: [m], capsules and cylinders.
        rotation: (3, 3) orientation of the shape in the world frame (fixed).
    """

    type: ShapeType = "sphere"
    radius: float = 0.0
    size: tuple[float, float, float] | None = None
    length: float = 0.0
    rotation: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def __post_init__(self) -> None:
        if self.type not in SHAPES:
            raise ValueError(f"obstacle shape must be one of {SHAPES}, got {self.type!r}")
        if not (np.isfinite(self.radius) and self.radius >= 0 and np.isfinite(self.length) and self.length >= 0):
            raise ValueError(f"{self.type}: radius and length must be finite and ≥ 0 m")
        if self.type == "box":
            if self.size is None or len(self.size) != 3 or not all(np.isfinite(s) and s > 0 for s in self.size):
                raise ValueError(f"box: size must be three finite extents > 0 m, got {self.size}")
        if self.type in ("capsule", "cylinder") and (self.radius <= 0 or self.length <= 0):
            raise ValueError(f"{self.type}: radius and length must be > 0 m")
        R = np.asarray(self.rotation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("obstacle rotation must be a 3×3 rotation matrix")

    @property
    def matrix(self) -> np.ndarray:
        """The rotation as a (3, 3) array."""
        return np.asarray(self.rotation, dtype=float)

    def bound_parameters(self) -> tuple[float, float, float]:
        """The broad phase's description of the shape (see :func:`_pair_lower_bounds`): radius
        (spheres), half extents (boxes), radius and half length (capsules, cylinders) [m]."""
        if self.type == "box":
            return tuple(0.5 * float(e) for e in self.size)  # type: ignore[union-attr,return-value]
        return (self.radius, 0.5 * self.length, 0.0)

    def coal_geometry(self) -> coal.CollisionGeometry:
        """The coal primitive of this shape."""
        if self.type == "sphere":
            return coal.Sphere(self.radius)
        if self.type == "box":
            return coal.Box(*self.size)  # type: ignore[misc]
        if self.type == "capsule":
            return coal.Capsule(self.radius, self.length)
        if self.type == "cylinder":
            return coal.Cylinder(self.radius, self.length)
        return coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)


#: Convex hulls of mesh files already built, by (file, scale): qhull takes ≈ 0.6 ms per UR5 mesh
#: and a campaign builds a robot per episode. Shared between models (coal reads them only).
_HULLS: dict[tuple[str, tuple[float, ...]], coal.ConvexBase] = {}


def _convex_hull(obj: pin.GeometryObject) -> coal.ConvexBase:
    """The convex hull of a geometry object's mesh (coal's qhull wrapper), built once per mesh
    file and scale; a mesh not read from a file is not kept."""
    key = (obj.meshPath, tuple(np.asarray(obj.meshScale, dtype=float).tolist()))
    hull = _HULLS.get(key) if obj.meshPath else None
    if hull is None:
        shape = obj.geometry
        shape.buildConvexHull(True, "Qt")
        hull = shape.convex
        if obj.meshPath:
            _HULLS[key] = hull
    return hull


class CollisionModel:
    """The robot's collision geometry (convex hulls) plus obstacle shapes, for distance queries.

    One per :class:`~softprio.robot.Robot` (``robot.collision``), shared by every collision
    constraint of a controller. It reads the joint placements of ``robot.data`` (filled by the
    tick's kinematics pass) and updates geometry placements at most once per state.
    """

    def __init__(self, robot: PlacedRobot) -> None:
        model, data, collision_model = robot.model, robot.data, robot.collision_model
        self.robot, self.model, self.data = robot, model, data
        self._stamp = -1
        self.geometry = pin.GeometryModel()
        for g in collision_model.geometryObjects:
            obj = g.copy()
            if isinstance(obj.geometry, coal.BVHModelBase):
                obj.geometry = _convex_hull(obj)
            self.geometry.addGeometryObject(obj)
        #: Names of the robot's collision geometries, in order.
        self.robot_geometries = [g.name for g in self.geometry.geometryObjects]
        self._srdf_pairs = [
            (p.first, p.second) for p in collision_model.collisionPairs
        ]  # pairs example-robot-data keeps after its SRDF's disabled ones
        self._obstacles: dict[str, int] = {}
        self._shapes: dict[str, Shape] = {}
        #: Queries whose EPA failed on a deep penetration (replaced, see :meth:`_deep`).
        self.deep_penetrations = 0
        self._pairs: dict[tuple[int, int], int] = {}
        self._gdata: pin.GeometryData | None = None

    # ------------------------------------------------------------------ building
    def select(self, patterns: list[str] | str) -> list[str]:
        """Robot geometry names matching ``patterns`` (names, glob patterns, or ``all``);
        geometries are named after their links (``wrist_2_link_0``), so ``wrist_*`` works.
        Raises naming a pattern that matches nothing."""
        if patterns == "all" or patterns == ["all"]:
            return list(self.robot_geometries)
        chosen: list[str] = []
        for pat in [patterns] if isinstance(patterns, str) else patterns:
            hits = [n for n in self.robot_geometries if fnmatch.fnmatchcase(n, pat)]
            if not hits:
                raise UnknownFrameError(f"no collision geometry matches {pat!r}; the robot has {self.robot_geometries}")
            chosen += [h for h in hits if h not in chosen]
        return chosen

    def add_obstacle(self, name: str, shape: Shape) -> None:
        """Register an obstacle shape (once per name; a second call must give the same shape)."""
        key = f"obstacle:{name}"
        if name in self._obstacles:
            if self._shapes[name] != shape:
                raise ValueError(f"obstacle {name!r} is registered with another shape ({self._shapes[name]})")
            return
        self._shapes[name] = shape
        obj = pin.GeometryObject(key, 0, pin.SE3(shape.matrix, np.zeros(3)), shape.coal_geometry())
        self._obstacles[name] = self.geometry.addGeometryObject(obj)
        self._gdata = None

    def self_pairs(self, exclude_adjacent: bool = True) -> list[tuple[str, str]]:
        """The robot's self-collision pairs: example-robot-data's (its SRDF's disabled pairs
        removed), minus geometries of the same or adjacent joints when ``exclude_adjacent``."""
        out = []
        for a, b in self._srdf_pairs:
            ga, gb = self.geometry.geometryObjects[a], self.geometry.geometryObjects[b]
            ja, jb = ga.parentJoint, gb.parentJoint
            if exclude_adjacent and (ja == jb or self.model.parents[ja] == jb or self.model.parents[jb] == ja):
                continue
            out.append((ga.name, gb.name))
        return out

    def pair(self, first: str, second: str, obstacle: bool) -> int:
        """Index of the distance pair (robot geometry, obstacle) or (geometry, geometry)."""
        a = self.geometry.getGeometryId(first)
        if a >= len(self.robot_geometries):
            raise UnknownFrameError(f"no robot collision geometry {first!r}; the robot has {self.robot_geometries}")
        if obstacle:
            if second not in self._obstacles:
                raise UnknownFrameError(f"no obstacle shape {second!r} registered")
            b = self._obstacles[second]
        else:
            b = self.geometry.getGeometryId(second)
            if b >= len(self.robot_geometries):
                raise UnknownFrameError(
                    f"no robot collision geometry {second!r}; the robot has {self.robot_geometries}"
                )
        key = (a, b)
        if key not in self._pairs:
            self._pairs[key] = len(self._pairs)
            self.geometry.addCollisionPair(pin.CollisionPair(a, b))
            self._gdata = None
        return self._pairs[key]

    # ------------------------------------------------------------------ queries
    def _ensure(self) -> pin.GeometryData:
        if self._gdata is None:
            # (n_geometries, nv): 1 on the joints that move each robot geometry (0 for obstacles).
            objects = self.geometry.geometryObjects
            self._support_mask = np.zeros((len(objects), self.model.nv))
            for k, g in enumerate(objects[: len(self.robot_geometries)]):
                for j in self.model.supports[g.parentJoint][1:]:
                    self._support_mask[k, self.model.joints[j].idx_v] = 1.0
            # Pinocchio may order pairs itself; map each of ours to its index in the model.
            self._gdata = pin.GeometryData(self.geometry)
            self._stamp = -1  # new data: placements not computed yet
            self._keys = list(self._pairs)
            self._pair_geometries = np.array(self._keys, dtype=np.int64).reshape(-1, 2)
            self._index = [self.geometry.findCollisionPair(pin.CollisionPair(a, b)) for a, b in self._keys]
            self._index_array = np.array(self._index, dtype=np.int64)
            for req in self._gdata.distanceRequests:
                req.enable_signed_distance = True
                # With coal's default 1e-6 m, repeated queries of one state differ by up to 1e-9 m
                # and d is too rough for finite differences; 1e-11 m gives 4e-12 m at the same
                # cost per query (≈ 2 µs, measured on a cylinder against a UR5 link hull).
                req.gjk_tolerance = GJK_TOLERANCE
                req.epa_tolerance = EPA_TOLERANCE
                # No warm start from the previous query: a result depends on its inputs only
                # (with Pinocchio's default the request keeps the last support as its next guess,
                # and two controllers on one state gave witness points 6e-7 m apart; the flag is
                # deprecated in coal but still what Pinocchio reads).
                req.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", DeprecationWarning)
                    req.enable_cached_gjk_guess = False
            # Every pair inactive: a batch query (:meth:`_compute_pairs`) switches on the ones it needs.
            for k in range(len(self.geometry.collisionPairs)):
                self._gdata.deactivateCollisionPair(k)
            self._active = np.zeros(len(self.geometry.collisionPairs), dtype=bool)
            self._bounds_init(objects, self._gdata)
        return self._gdata

    def _compute_pairs(self, indices: np.ndarray) -> None:
        """Distance results of the model's collision pairs ``indices`` (Pinocchio's pair
        indices) in one call into Pinocchio: the pairs' active flags are set to exactly these
        (switching only those that change) and ``computeDistances`` runs over the active ones."""
        gd = self._gdata
        for k in _switch_active(indices, self._active).tolist():
            if k >= 0:
                gd.activateCollisionPair(k)
            else:
                gd.deactivateCollisionPair(-1 - k)
        if indices.size:
            pin.computeDistances(self.geometry, gd)

    def update(self, obstacles: dict[str, np.ndarray]) -> None:
        """Geometry placements from the joint placements in ``data`` (once per kinematics pass,
        ``robot.stamp``) and the given obstacles' measured centres [m]."""
        gd = self._ensure()
        if self._stamp != self.robot.stamp:
            pin.updateGeometryPlacements(self.model, self.data, self.geometry, gd)
            self._stamp = self.robot.stamp
        for name, centre in obstacles.items():
            self._bound_centres[self._obstacles[name]] = centre
        _place(self._placement_addr, self._bound_local, self._bound_centres, self._obstacle_index,
               self._obstacle_addr)  # fmt: skip

    def obstacle_indices(self, names: list[str]) -> np.ndarray:
        """The geometry indices of registered obstacles: their rows of :meth:`obstacle_centres`."""
        return np.array([self._obstacles[n] for n in names], dtype=np.int64)

    def obstacle_centres(self) -> np.ndarray:
        """The (n_geometries, 3) buffer whose obstacle rows hold the measured centres [m] the
        next query places the obstacles at (written by the compiled tick in place)."""
        self._ensure()
        return self._bound_centres

    def _bounds_init(self, objects: list, gd: pin.GeometryData) -> None:
        """The broad phase's per-geometry data: robot geometries are bounded by the sphere
        around their hull's local AABB (coal's ``aabb_center``, ``aabb_radius``), obstacles are
        described exactly by their shape (:meth:`Shape.bound_parameters`); and the addresses
        of the placements and distance results read in place (:mod:`softprio.inplace`)."""
        n = len(objects)
        self._bound_kind = np.full(n, ROBOT_BOUND, dtype=np.int64)
        self._bound_param = np.zeros((n, 3))
        self._bound_rot = np.tile(np.eye(3), (n, 1, 1))
        self._bound_local = np.zeros((n, 3))
        self._bound_centres = np.zeros((n, 3))
        for k, g in enumerate(objects[: len(self.robot_geometries)]):
            g.geometry.computeLocalAABB()
            self._bound_local[k] = g.geometry.aabb_center
            self._bound_param[k, 0] = g.geometry.aabb_radius
        for name, k in self._obstacles.items():
            shape = self._shapes[name]
            self._bound_kind[k] = SHAPES.index(shape.type)
            self._bound_param[k] = shape.bound_parameters()
            self._bound_rot[k] = shape.matrix
        self._pair_first = np.ascontiguousarray(self._pair_geometries[:, 0])
        self._pair_second = np.ascontiguousarray(self._pair_geometries[:, 1])
        robot = range(len(self.robot_geometries))
        self._placement_addr = np.array(
            [(gd.oMg[k].rotation.ctypes.data, gd.oMg[k].translation.ctypes.data) for k in robot], dtype=np.int64
        ).reshape(-1, 2)
        self._obstacle_index = np.array(sorted(self._obstacles.values()), dtype=np.int64)
        self._obstacle_addr = np.array([gd.oMg[int(k)].translation.ctypes.data for k in self._obstacle_index],
                                       dtype=np.int64)  # fmt: skip
        # coal's DistanceResult holds min_distance, normal, nearest_points[0], [1] as 10
        # consecutive doubles; the normal's view gives the address (checked in _check_inplace).
        self._result_addr = np.array(
            [gd.distanceResults[k].normal.ctypes.data - 8 for k in self._index], dtype=np.int64
        )
        #: (n_pairs + 1, 10) results written from Python: by the fallback reads and for failed
        #: deep-penetration queries (same layout as coal's).
        self._scratch = np.zeros((len(self._index) + 1, RESULT_SIZE))
        self._inplace = self._check_inplace(gd)

    def _check_inplace(self, gd: pin.GeometryData) -> bool:
        """Whether the in-place reads of placements and distance results agree with the Python
        API on this build (two pairs' queries and every robot geometry's placement)."""
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, gd)
        self._stamp = -1
        got = np.zeros((len(self.robot_geometries), 4, 4))
        read_placements(self._placement_addr, got)
        if not all(np.array_equal(h, gd.oMg[k].homogeneous) for k, h in enumerate(got)):
            return False
        for pair in range(min(2, len(self._index))):
            r = pin.computeDistance(self.geometry, gd, self._index[pair])
            expected = np.concatenate([[r.min_distance], r.normal, r.getNearestPoint1(), r.getNearestPoint2()])
            found = np.zeros(RESULT_SIZE)
            _copy_result(self._result_addr[pair], found)
            if not np.array_equal(found, expected):
                return False
        return True

    def lower_bounds(self, pairs: np.ndarray, obstacles: dict[str, np.ndarray]) -> np.ndarray:
        """Lower bounds on the pairs' signed distances [m] (n,), from bounding spheres of the
        robot's geometries and the obstacles' exact shapes; valid wherever they are > 0 (then
        the bodies are apart and d ≥ bound). No coal query: ≈ 1 µs for a few dozen pairs."""
        self.update(obstacles)
        out = np.empty(len(pairs))
        _pair_lower_bounds(pairs, *self._bound_data(), out)
        return out

    def _bound_data(self) -> tuple[np.ndarray, ...]:
        return (self._pair_first, self._pair_second, self._bound_centres, self._bound_kind, self._bound_param,
                self._bound_rot)  # fmt: skip

    def distance(self, pair: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(d [m], p_first, p_second, n) of a pair after :meth:`update`; n is the unit
        normal from the second body to the first (the direction that increases d)."""
        gd = self._ensure()
        res = pin.computeDistance(self.geometry, gd, self._index[pair])
        if not res.min_distance > EPA_FAILED:
            return self._deep(pair)
        n = -res.normal  # coal's normal points from the first body to the second
        return float(res.min_distance), res.getNearestPoint1(), res.getNearestPoint2(), n

    def min_distances(self, groups: list[np.ndarray], obstacles: dict[str, np.ndarray]) -> np.ndarray:
        """Per group of pairs, the smallest signed distance [m] among them, exact: a group's
        pairs are queried in the order of their lower bounds (:meth:`lower_bounds`) and the
        search stops at the first positive bound that is no smaller than the best distance
        found, since every later pair is at least that far (≈ 1-2 queries instead of all)."""
        gd = self._ensure()
        bounds = self.lower_bounds(np.concatenate(groups), obstacles)
        out = np.empty(len(groups))
        start = 0
        for g, pairs in enumerate(groups):
            b = bounds[start : start + len(pairs)]
            start += len(pairs)
            best = np.inf
            for i in np.argsort(b, kind="stable").tolist():
                if b[i] > 0.0 and b[i] >= best:
                    break
                p = int(pairs[i])
                d = pin.computeDistance(self.geometry, gd, self._index[p]).min_distance
                best = min(best, d if d > EPA_FAILED else self._deep(p)[0])
            out[g] = best
        return out

    def _deep(self, pair: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """A failed deep-penetration query: d = −(the first body's bounding radius), normal
        along the line between the bodies' frames, witness points at those frames; the
        constraint then pushes the link out along that line. Counted in ``deep_penetrations``."""
        self.deep_penetrations += 1
        gd = self._gdata
        a, b = self._keys[pair]
        pa, pb = gd.oMg[a].translation.copy(), gd.oMg[b].translation.copy()
        u = pa - pb
        norm = float(np.linalg.norm(u))
        n = u / norm if norm > 1e-12 else np.array([0.0, 0.0, 1.0])
        shape = self.geometry.geometryObjects[a].geometry
        shape.computeLocalAABB()
        return -float(shape.aabb_radius), pa, pb, n

    def evaluate_pairs(
        self,
        pairs: np.ndarray,
        obstacles: dict[str, np.ndarray],
        velocities: np.ndarray,
        floors: np.ndarray | None = None,
        separation: np.ndarray | None = None,
        out: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Many pairs at once, as their functions' ``evaluate`` would give them one by one:
        g = −d (n,), ∂g/∂q (n, nv), ∂g/∂t = nᵀ ṗ_o (n,) and the tightening (n,) [m], with
        ``velocities`` (n, 3) the second body's velocity (the obstacle's; 0 for a robot geometry).

        ``separation`` (n,) [s]: T per pair, for a kept distance that grows with the obstacle's
        approach speed: tightening = T max(0, nᵀ ṗ_o) (see :class:`~softprio.objectives.CollisionClearance`).
        ``floors`` (n,), in g's units: a pair with g + tightening below its floor needs no
        gradient (its constraint row is out of the QP) and gets ∂g/∂q = 0, ∂g/∂t = 0; where the
        broad phase (:meth:`lower_bounds`, with T‖ṗ_o‖ for the tightening) already proves it, the
        coal query is skipped and g is reported as −(the lower bound), an over-estimate of g.

        ``out``: the four result arrays to fill (e.g. views into the compiled tick's buffer),
        instead of new ones.

        Why batched: a Python call per pair with its own reads costs ≈ 11 µs; here the queried
        pairs are computed in one call into Pinocchio (:meth:`_compute_pairs`) and their
        results are read in place by Numba with the gradients (:func:`_results_to_rows`)."""
        gd = self._ensure()
        n = len(pairs)
        if out is None:
            value, grad, rate, tightening = np.empty(n), np.zeros((n, self.model.nv)), np.zeros(n), np.zeros(n)
        else:
            value, grad, rate, tightening = out
            grad[:] = 0.0
            rate[:] = 0.0
            tightening[:] = 0.0
        separation = np.zeros(n) if separation is None else separation
        self.update(obstacles)
        if floors is None:
            floors = np.full(n, -np.inf)
            near = np.arange(n)
        else:
            near = _broad_phase(pairs, *self._bound_data(), separation, velocities, floors, value, tightening)
        geometry, queries = self.geometry, self._index_array[pairs[near]]
        if self._inplace:
            self._compute_pairs(queries)
            addr = self._result_addr[pairs]
        else:  # the same numbers, copied through the Python API
            addr = self._scratch.ctypes.data + RESULT_BYTES * np.arange(n, dtype=np.int64)
            for i, k in zip(near.tolist(), queries.tolist(), strict=True):
                r = pin.computeDistance(geometry, gd, k)
                self._scratch[i] = (r.min_distance, *r.normal, *r.getNearestPoint1(), *r.getNearestPoint2())
        J = self.data.J
        args = (pairs, self._pair_first, self._pair_second, floors, separation, self._support_mask, J, velocities)
        deep = _results_to_rows(near, addr, *args, value, grad, rate, tightening)
        if deep.size:
            spare = self._scratch.ctypes.data + RESULT_BYTES * len(self._index)
            for i in deep.tolist():
                d, pa, pb, nrm = self._deep(int(pairs[i]))
                self._scratch[-1] = (d, *-nrm, *pa, *pb)  # in coal's layout: its normal is −n
                addr[i] = spare
                _results_to_rows(np.array([i]), addr, *args, value, grad, rate, tightening)
        return value, grad, rate, tightening


#: Doubles of one distance result read in place: min_distance, normal (3), nearest points (2 × 3).
RESULT_SIZE = 10
RESULT_BYTES = 8 * RESULT_SIZE


@njit(cache=True)
def _switch_active(indices, active):
    """Make ``active`` (bool per pair) true exactly at ``indices``; returns the switches, k for
    a pair k switched on, −1 − k for one switched off."""
    want = np.zeros(active.size, dtype=np.bool_)
    for k in indices:
        want[k] = True
    out = np.empty(active.size, dtype=np.int64)
    n = 0
    for k in range(active.size):
        if want[k] != active[k]:
            out[n] = k if want[k] else -1 - k
            n += 1
            active[k] = want[k]
    return out[:n]


@njit(cache=True)
def _copy_result(address, out):
    r = carray(as_float_pointer(address), (RESULT_SIZE,))
    for k in range(RESULT_SIZE):
        out[k] = r[k]


@njit(cache=True)
def _place(placement_addr, local, centres, obstacle_index, obstacle_addr):
    """Robot geometries' bounding-sphere centres (world) from their placements read in place,
    and each obstacle's measured centre written into its placement's translation."""
    for k in range(placement_addr.shape[0]):
        R = farray(as_float_pointer(placement_addr[k, 0]), (3, 3))
        t = carray(as_float_pointer(placement_addr[k, 1]), (3,))
        for a in range(3):
            centres[k, a] = t[a] + R[a, 0] * local[k, 0] + R[a, 1] * local[k, 1] + R[a, 2] * local[k, 2]
    for j in range(obstacle_index.size):
        t = carray(as_float_pointer(obstacle_addr[j]), (3,))
        for a in range(3):
            t[a] = centres[obstacle_index[j], a]


@njit(cache=True)
def _results_to_rows(
    rows, addr, pairs, first, second, floors, separation, support, J, velocities, value, grad, rate, tight
):
    """value, grad, rate and tight of each listed row from its distance result at ``addr[i]``
    (coal's layout: d, normal from the first body to the second, witness points): g = −d, the
    tightening T max(0, n̂ᵀṗ_o) and, where g + tightening ≥ floor, ∂g/∂q = (n̂ᵀ J_b(p_b) −
    n̂ᵀ J_a(p_a)) with n̂ = −normal, written through the world joint Jacobians J as the spatial
    force [n̂; p × n̂] and each body's support mask, and ∂g/∂t = n̂ᵀ ṗ_o. Returns the rows whose
    query failed (EPA on a deep penetration)."""
    failed = np.zeros(rows.size, dtype=np.int64)
    nf = 0
    nv = J.shape[1]
    wa, wb = np.empty(6), np.empty(6)
    for i in rows:
        r = carray(as_float_pointer(addr[i]), (RESULT_SIZE,))
        if not r[0] > EPA_FAILED:
            failed[nf] = i
            nf += 1
            continue
        n0, n1, n2 = -r[1], -r[2], -r[3]
        approach = n0 * velocities[i, 0] + n1 * velocities[i, 1] + n2 * velocities[i, 2]
        value[i] = -r[0]
        tight[i] = separation[i] * max(approach, 0.0)
        if value[i] + tight[i] < floors[i]:
            continue
        for w, o in ((wa, 4), (wb, 7)):
            w[0], w[1], w[2] = n0, n1, n2
            w[3] = r[o + 1] * n2 - r[o + 2] * n1
            w[4] = r[o + 2] * n0 - r[o] * n2
            w[5] = r[o] * n1 - r[o + 1] * n0
        a, b = first[pairs[i]], second[pairs[i]]
        for c in range(nv):
            sa, sb = 0.0, 0.0
            for k in range(6):
                sa += wa[k] * J[k, c]
                sb += wb[k] * J[k, c]
            grad[i, c] = sb * support[b, c] - sa * support[a, c]
        rate[i] = approach
    return failed[:nf]


@njit(cache=True)
def _broad_phase(pairs, first, second, centres, kind, param, rot, separation, velocities, floors, value, tight):
    """The rows that need a coal query; the others get value = −(lower bound), an over-estimate
    of g, and tight = T‖ṗ_o‖, one of the tightening, with value + tight < floor. The bound
    proves that only where it proves the bodies apart (bound > 0)."""
    bound = np.empty(pairs.size)
    _pair_lower_bounds(pairs, first, second, centres, kind, param, rot, bound)
    near = np.empty(pairs.size, dtype=np.int64)
    count = 0
    for i in range(pairs.size):
        v = velocities[i]
        value[i] = -bound[i]
        tight[i] = separation[i] * np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if value[i] + tight[i] >= floors[i] or bound[i] <= 0.0:
            near[count] = i
            count += 1
    return near[:count]


@njit(cache=True)
def _pair_lower_bounds(pairs, first, second, centres, kind, param, rot, out):
    """out[i] ≤ signed distance of pair i wherever out[i] > 0: the distance from the first
    geometry's bounding sphere (centre ``centres[a]``, radius ``param[a, 0]``) to the second
    body, a robot geometry's bounding sphere (kind −1) or an obstacle shape in its own frame
    (kinds as SHAPES: sphere, box, capsule, cylinder, plane; ``rot`` its orientation)."""
    for i in range(pairs.size):
        a, b = first[pairs[i]], second[pairs[i]]
        d0 = centres[a, 0] - centres[b, 0]
        d1 = centres[a, 1] - centres[b, 1]
        d2 = centres[a, 2] - centres[b, 2]
        k = kind[b]
        if k == -1:
            out[i] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - param[a, 0] - param[b, 0]
            continue
        R = rot[b]  # x = Rᵀ (c_a − c_b), the centre in the obstacle's frame
        x0 = R[0, 0] * d0 + R[1, 0] * d1 + R[2, 0] * d2
        x1 = R[0, 1] * d0 + R[1, 1] * d1 + R[2, 1] * d2
        x2 = R[0, 2] * d0 + R[1, 2] * d1 + R[2, 2] * d2
        p = param[b]
        if k == 0:  # sphere
            s = np.sqrt(x0 * x0 + x1 * x1 + x2 * x2) - p[0]
        elif k == 1:  # box, half extents p
            q0, q1, q2 = abs(x0) - p[0], abs(x1) - p[1], abs(x2) - p[2]
            o0, o1, o2 = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
            s = np.sqrt(o0 * o0 + o1 * o1 + o2 * o2) + min(max(q0, max(q1, q2)), 0.0)
        elif k == 2:  # capsule: radius p[0] around the segment z ∈ [−p[1], p[1]]
            z = x2 - min(max(x2, -p[1]), p[1])
            s = np.sqrt(x0 * x0 + x1 * x1 + z * z) - p[0]
        elif k == 3:  # cylinder: radius p[0], z ∈ [−p[1], p[1]]
            qa = np.sqrt(x0 * x0 + x1 * x1) - p[0]
            qb = abs(x2) - p[1]
            oa, ob = max(qa, 0.0), max(qb, 0.0)
            s = np.sqrt(oa * oa + ob * ob) + min(max(qa, qb), 0.0)
        else:  # half-space z ≤ 0
            s = x2
        out[i] = s - param[a, 0]
