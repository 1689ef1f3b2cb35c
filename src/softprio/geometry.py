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
from typing import TYPE_CHECKING, Literal

import coal
import numpy as np
import pinocchio as pin

from softprio.errors import UnknownFrameError

if TYPE_CHECKING:
    from softprio.robot import Robot

#: coal reports −DBL_MAX when EPA fails on a deep penetration (a link hull through a thin
#: cylinder); such a query is replaced by the centre-to-centre estimate below, and counted.
EPA_FAILED = -1e3

#: Convergence tolerance of coal's GJK distance queries [m] (and of EPA in penetration).
GJK_TOLERANCE, EPA_TOLERANCE = 1e-11, 1e-9

ShapeType = Literal["sphere", "box", "capsule", "cylinder", "plane"]
SHAPES: tuple[str, ...] = ("sphere", "box", "capsule", "cylinder", "plane")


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


class CollisionModel:
    """The robot's collision geometry (convex hulls) plus obstacle shapes, for distance queries.

    One per :class:`~softprio.robot.Robot` (``robot.collision``), shared by every collision
    constraint of a controller. It reads the joint placements of ``robot.data`` (filled by the
    tick's kinematics pass) and updates geometry placements at most once per state.
    """

    def __init__(self, robot: Robot) -> None:
        model, data, collision_model = robot.model, robot.data, robot.collision_model
        self.robot, self.model, self.data = robot, model, data
        self._stamp = -1
        self.geometry = pin.GeometryModel()
        for g in collision_model.geometryObjects:
            obj = g.copy()
            shape = obj.geometry
            if isinstance(shape, coal.BVHModelBase):
                shape.buildConvexHull(True, "Qt")
                obj.geometry = shape.convex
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
            self._mask_cache: dict = {}
            self._index = [self.geometry.findCollisionPair(pin.CollisionPair(a, b)) for a, b in self._keys]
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
        return self._gdata

    def update(self, obstacles: dict[str, np.ndarray]) -> None:
        """Geometry placements from the joint placements in ``data`` (once per kinematics pass,
        ``robot.stamp``) and the given obstacles' measured centres [m]."""
        gd = self._ensure()
        if self._stamp != self.robot.stamp:
            pin.updateGeometryPlacements(self.model, self.data, self.geometry, gd)
            self._stamp = self.robot.stamp
        for name, centre in obstacles.items():
            gd.oMg[self._obstacles[name]].translation = centre

    def distance(self, pair: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(d [m], p_first, p_second, n) of a pair after :meth:`update`; n is the unit
        normal from the second body to the first (the direction that increases d)."""
        gd = self._ensure()
        res = pin.computeDistance(self.geometry, gd, self._index[pair])
        if not res.min_distance > EPA_FAILED:
            return self._deep(pair)
        n = -res.normal  # coal's normal points from the first body to the second
        return float(res.min_distance), res.getNearestPoint1(), res.getNearestPoint2(), n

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
        self, pairs: np.ndarray, obstacles: dict[str, np.ndarray], velocities: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Many pairs at once, as their functions' ``evaluate`` would give them one by one:
        g = −d (n,), ∂g/∂q (n, nv) and ∂g/∂t = nᵀ ṗ_o (n,), with ``velocities`` (n, 3) the
        second body's velocity (the obstacle's; 0 for a robot geometry). Why: one Python call per
        pair costs ≈ 11 µs, here ≈ 3 µs (one distance query and the results' reads per pair, the
        gradients as one product with the world joint Jacobians)."""
        gd = self._ensure()
        self.update(obstacles)
        geometry, index = self.geometry, self._index
        n = len(pairs)
        value = np.empty(n)
        # Per pair: [n; p_a × n] and [n; p_b × n], filled in place (n×3 array ops cost more
        # than they save at a few dozen pairs).
        wa, wb = np.empty((n, 6)), np.empty((n, 6))
        for i, p in enumerate(pairs):
            r = pin.computeDistance(geometry, gd, index[p])
            if r.min_distance > EPA_FAILED:
                value[i] = -r.min_distance
                wa[i, :3] = wb[i, :3] = -r.normal
                wa[i, 3:] = r.getNearestPoint1()
                wb[i, 3:] = r.getNearestPoint2()
            else:
                d, pa, pb, nrm = self._deep(p)
                value[i], wa[i, :3], wb[i, :3], wa[i, 3:], wb[i, 3:] = -d, nrm, nrm, pa, pb
        nrm, pa, pb = wa[:, :3], wa[:, 3:].copy(), wb[:, 3:].copy()
        for w, p in ((wa, pa), (wb, pb)):
            w[:, 3] = p[:, 1] * nrm[:, 2] - p[:, 2] * nrm[:, 1]
            w[:, 4] = p[:, 2] * nrm[:, 0] - p[:, 0] * nrm[:, 2]
            w[:, 5] = p[:, 0] * nrm[:, 1] - p[:, 1] * nrm[:, 0]
        J = self.data.J
        masks = self._pair_masks(pairs)
        grad = (wb @ J) * masks[1] - (wa @ J) * masks[0]
        rate = (nrm * velocities).sum(axis=1)
        return value, grad, rate

    def _pair_masks(self, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Support masks (n, nv) of the pairs' first and second bodies (cached per pair list)."""
        key = pairs.tobytes()
        if self._mask_cache.get("key") != key:
            g = self._pair_geometries[pairs]
            self._mask_cache = {"key": key, "masks": (self._support_mask[g[:, 0]], self._support_mask[g[:, 1]])}
        return self._mask_cache["masks"]
