"""The closest approach of the robot's collision meshes to each obstacle's centre over a run,
exact, from a fraction of the ticks.

Moving a revolute joint by Δθ moves every point of the links it carries by at most ρ·abs(Δθ),
where ρ bounds their distance from the joint's origin in any configuration (link offsets
down the chain plus the geometry's bounding sphere). A point's (signed) distance to a convex
body changes no faster than the body's points move, so between any two ticks a and j

    ``abs(d_j − d_a) ≤ Σ_i ρ_i abs(θ_j,i − θ_a,i) + ‖p_j − p_a‖``   (p: the obstacle's centre).

The distances are computed exactly (coal) on every ``stride``-th tick; a tick between two
queried ticks a and b gets the lower bound max(d_a − D(a, j), d_b − D(j, b)), and an interval
is split (at its lowest bound) only while some bound in it is below the smallest distance found
so far. Every tick left out is provably no closer than the minimum returned.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from softprio.geometry import CollisionModel

#: Joint types whose motion is a rotation about a fixed axis through the joint's origin.
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
             "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")  # fmt: skip


def joint_reach(model: CollisionModel, geometries: list[int]) -> np.ndarray | None:
    """ρ (nv,) [m/rad]: per joint, an upper bound on the distance from its origin to any point
    of the given robot geometries that it moves, valid in every configuration; 0 for joints
    that move none of them. None when a joint moving them is not revolute (a prismatic joint or
    a floating base would need another bound)."""
    pmodel = model.model
    reach = np.zeros(pmodel.nv)
    for k in geometries:
        g = model.geometry.geometryObjects[k]
        shape = g.geometry
        shape.computeLocalAABB()
        radius = float(np.linalg.norm(g.placement.act(np.asarray(shape.aabb_center)))) + float(shape.aabb_radius)
        if not _chain_reach(pmodel, g.parentJoint, radius, reach):
            return None
    return reach


def frame_reach(pmodel, frame_id: int) -> np.ndarray | None:
    """ρ (nv,) [m/rad] of one frame's origin, as :func:`joint_reach` gives it for geometries."""
    frame = pmodel.frames[frame_id]
    reach = np.zeros(pmodel.nv)
    radius = float(np.linalg.norm(frame.placement.translation))
    return reach if _chain_reach(pmodel, frame.parentJoint, radius, reach) else None


def _chain_reach(pmodel, parent: int, radius: float, reach: np.ndarray) -> bool:
    """Raise ``reach`` to bound the distance from each joint of the chain up to ``parent`` to any
    point within ``radius`` of ``parent``'s origin; False when a joint of it is not revolute."""
    chain = list(pmodel.supports[parent])[1:]  # root's child ... parent joint
    for depth, j in enumerate(chain):
        joint = pmodel.joints[j]
        if joint.shortname() not in _REVOLUTE:
            return False
        below = sum(float(np.linalg.norm(pmodel.jointPlacements[i].translation)) for i in chain[depth + 1 :])
        reach[joint.idx_v] = max(reach[joint.idx_v], below + radius)
    return True


def angle_steps(theta: np.ndarray, ref: np.ndarray, wrap: np.ndarray) -> np.ndarray:
    """abs(θ − θ_ref) per joint, the short way round on the joints flagged in ``wrap``."""
    d = np.abs(theta - ref)
    d[:, wrap] = np.minimum(d[:, wrap], 2.0 * np.pi - np.mod(d[:, wrap], 2.0 * np.pi))
    return d


def closest_approach(
    model: CollisionModel,
    groups: list[np.ndarray],
    keys: list[str],
    theta: np.ndarray,
    qs: np.ndarray,
    centres: np.ndarray,
    reach: np.ndarray,
    wrap: np.ndarray,
    stride: int = 64,
) -> tuple[np.ndarray, np.ndarray]:
    """Per obstacle, the smallest distance [m] over the ticks between the pairs of its group and
    its centre, exact; and the (T, n_obstacles) distances of the ticks that were queried (NaN
    elsewhere). ``theta`` (T, nv) joint angles, ``qs`` (T, nq) configurations, ``centres``
    (T, n_obstacles, 3) the obstacles' true centres, ``reach`` from :func:`joint_reach`, ``wrap``
    the continuous joints (bool, nv). The search is :func:`bounded_minima`'s."""

    def distances(k: int) -> np.ndarray:
        model.robot.update_placements(qs[k], frames=False)
        return model.min_distances(groups, dict(zip(keys, centres[k], strict=True)))

    return bounded_minima(distances, len(keys), theta, centres, np.broadcast_to(reach, (len(keys), len(reach))),
                          wrap, stride)  # fmt: skip


def bounded_minima(
    measure,
    columns: int,
    theta: np.ndarray,
    centres: np.ndarray,
    reach: np.ndarray,
    wrap: np.ndarray,
    stride: int = 64,
) -> tuple[np.ndarray, np.ndarray]:
    """The column minima over the ticks of distance-like quantities, exact, from the fewest
    ticks a Lipschitz bound allows, and the (T, columns) values of the ticks measured (NaN
    elsewhere). ``measure(k)`` gives tick k's values (columns,); column c changes between ticks
    by at most ``reach[c] · |Δθ| + ‖Δcentres[:, c]‖`` (``reach`` (columns, nv) [m/rad], ``theta``
    (T, nv) joint angles, ``centres`` (T, columns, 3) [m] the points each column is measured to;
    zeros for none).

    Every ``stride``-th tick is queried; then, best first, each interval between two queried
    ticks whose interior bound is below a column's best value is split at its lowest bound (an
    interval of at most 8 ticks has its candidates queried), until no interval can hold a lower
    tick. When a third of the ticks are candidates or queried (a minimum that lasts, such as a
    link resting near a table's centre), every tick is queried instead."""
    import heapq

    n = len(theta)
    out = np.full((n, columns), np.nan)

    def query(k: int) -> None:
        out[k] = measure(k)

    def query_the_rest() -> tuple[np.ndarray, np.ndarray]:
        for k in np.flatnonzero(np.isnan(out[:, 0])).tolist():
            query(k)
        return np.min(out, axis=0), out

    def interior_bound(a: int, b: int) -> np.ndarray:
        """(b − a − 1, n_obstacles): the bounds of the ticks strictly between a and b."""
        inner = slice(a + 1, b)
        low = np.full((b - a - 1, columns), -np.inf)
        for end in (a, b):
            moved = angle_steps(theta[inner], theta[end], wrap) @ reach.T  # (m, columns)
            shift = np.linalg.norm(centres[inner] - centres[end], axis=2)  # (m, columns)
            low = np.maximum(low, out[end] - (moved + shift))
        return low

    ticks = np.unique(np.r_[np.arange(0, n, stride), n - 1])
    for k in ticks.tolist():
        query(k)
    best = np.min(out[ticks], axis=0)
    # Every tick's bound from the sampled ticks either side of it, at once; then only the
    # intervals with a bound below the best distance go on the heap.
    left = ticks[np.searchsorted(ticks, np.arange(n), side="right") - 1]
    right = ticks[np.minimum(np.searchsorted(ticks, np.arange(n), side="left"), len(ticks) - 1)]
    low = np.full((n, columns), -np.inf)
    for end in (left, right):
        moved = angle_steps(theta, theta[end], wrap) @ reach.T
        low = np.maximum(low, out[end] - (moved + np.linalg.norm(centres - centres[end], axis=2)))
    gap = np.min(low - best, axis=1)
    gap[ticks] = np.inf
    heap: list[tuple[float, int, int]] = []
    if np.sum(gap < 0.0) > n // 3:  # a closest approach this flat is cheaper queried tick by tick
        return query_the_rest()
    if len(ticks) > 1:
        lowest = np.minimum.reduceat(gap, ticks[:-1])  # per interval [a, b), b excluded (inf there)
        for i in np.flatnonzero(lowest < 0.0).tolist():
            heapq.heappush(heap, (float(lowest[i]), int(ticks[i]), int(ticks[i + 1])))
    queried = len(ticks)
    while heap:
        if queried > n // 3:
            return query_the_rest()
        priority, a, b = heapq.heappop(heap)
        low = interior_bound(a, b)  # with today's best: the interval may have become hopeless
        lowest = (low - best).min(axis=1)
        if lowest.min() >= 0.0:
            continue
        if b - a <= 8:  # short: query its candidates, lowest bound first, while any can beat the best
            for i in np.argsort(lowest, kind="stable").tolist():
                if not (low[i] < best).any():
                    continue
                query(a + 1 + i)
                queried += 1
                best = np.minimum(best, out[a + 1 + i])
            continue
        k = a + 1 + int(np.argmin(lowest))
        query(k)
        queried += 1
        best = np.minimum(best, out[k])
        for lo, hi in ((a, k), (k, b)):  # checked when popped (lazily), in the parent's order
            if hi - lo >= 2:
                heapq.heappush(heap, (priority, lo, hi))
    return best, out


def wrapped_joints(robot) -> np.ndarray:
    """(nv,) bool: the continuous joints (angles the short way round)."""
    wrap = np.zeros(robot.nv, dtype=bool)
    wrap[robot.continuous] = True
    return wrap
