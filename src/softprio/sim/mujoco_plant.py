"""MuJoCo plant: the robot's own URDF simulated under joint torques.

The model is built from the same URDF that Pinocchio loaded (collision meshes only; MuJoCo
takes their convex hulls), with

- one torque motor per joint, ``ctrlrange`` = ± the URDF effort limit (MuJoCo clamps, the
  plant counts it),
- gravity (0, 0, −9.81) m/s², the robot's viscous joint damping, no armature,
- robot-robot contacts off (the URDF's meshes overlap at the joints) and robot-obstacle
  contacts on, so that a collision is a physical event that the plant counts,
- one mocap body per obstacle (a sphere of the obstacle's physical radius), moved by the
  world model at every simulation step,
- for every clearance constraint, a probe geom on the protected link (a capsule of the
  constraint's radius between its two frames, or a tiny sphere at its point) and a sphere of
  the safety distance on the obstacle, neither colliding nor massive, so that MuJoCo's own
  kinematics and distance query (``mj_geomDistance``) measure each margin independently of
  Pinocchio. A capsule whose frames are not fixed to one body falls back to sites at both
  frames and the segment distance computed from MuJoCo's site positions.

Frames: MuJoCo's world frame is the robot's world frame. Units: m, rad, s, N·m.
The integrator is MuJoCo's default (semi-implicit Euler, implicit in the joint damping).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from softprio.errors import SoftprioError
from softprio.objectives import Clearance, Constraint, SegmentClearance
from softprio.objectives.segment_clearance import closest_on_segment
from softprio.robot import Robot
from softprio.sim import mujoco_native
from softprio.sim.mujoco_model import mujoco_module, obstacle_geom, robot_spec
from softprio.sim.world import World

#: Robot geoms collide with obstacles (contype 1 & conaffinity 1) but not with each other.
_ROBOT_CONTYPE, _ROBOT_CONAFFINITY = 1, 0
_OBSTACLE_CONTYPE, _OBSTACLE_CONAFFINITY = 0, 1
_PROBE_CONTYPE, _SAFETY_CONAFFINITY = 2, 4
#: Frames of MuJoCo and Pinocchio must agree this well at the start [m].
FRAME_AGREEMENT = 1e-6
#: Radius of the sphere probing a point clearance [m] (added back to the measured distance).
PROBE_RADIUS = 1e-6
#: Distance queries are capped here [m]; clearances are far below.
DISTMAX = 10.0


def _safety_sphere(obstacle: str, radius: float) -> str:
    """Name of the hidden sphere of a safety distance [m] on an obstacle (shared by the
    collision rows measured from its centre at that distance)."""
    return f"softprio/collision_safety/{obstacle}/{radius:.6f}"


@dataclass(frozen=True)
class Clearances:
    """Clearances MuJoCo measures at the current state.

    Attributes:
        margin: per controller constraint, b − g [m] from MuJoCo's kinematics (NaN for
            constraints that are not clearances).
        mesh: per obstacle, the smallest distance [m] between any robot collision mesh and
            the obstacle's physical sphere (MuJoCo's ``mj_geomDistance``, capped at 1 m; NaN
            for an obstacle of radius 0).
    """

    margin: np.ndarray
    mesh: np.ndarray


class MujocoPlant:
    """The robot in MuJoCo, commanded by joint torques [N·m] held over each control period.

    Args:
        robot: the Pinocchio robot; its URDF, joint damping and effort limits build the model.
        q0, v0: start state [rad], [rad/s] in Pinocchio's joint order.
        control_dt: control period [s]; an integer multiple of ``timestep``.
        world: moves the obstacles' mocap bodies.
        constraints: the controller's constraints; clearances are measured for each.
        timestep: simulation step [s] (≤ 1 ms for a ≥ 1 kHz simulation).
        q_noise_std, v_noise_std: Gaussian noise of the measured joint state [rad], [rad/s].
        seed: seed of the measurement noise.
    """

    def __init__(
        self,
        robot: Robot,
        q0: np.ndarray,
        v0: np.ndarray,
        control_dt: float,
        world: World,
        constraints: list[Constraint] | None = None,
        timestep: float = 0.001,
        q_noise_std: float = 0.0,
        v_noise_std: float = 0.0,
        seed: int = 0,
    ) -> None:
        mujoco = self._mj = mujoco_module()
        if robot.continuous.size:
            names = [robot.joint_names[j] for j in robot.continuous]
            raise SoftprioError(
                f"MuJoCo plant: robot {robot.name!r} has continuous joints {names} (nq != nv), which this plant "
                "does not map yet; use plant: kinematic"
            )
        multi = [n for n, value in robot.locked_joints.items() if value is None]
        if multi:
            raise SoftprioError(
                f"MuJoCo plant: locked multi-DoF joints {multi} (a floating base welded in place) are not supported; "
                "MuJoCo builds the URDF with its root fixed at the origin"
            )
        if not 0 < timestep <= control_dt:
            raise ValueError(f"timestep must be in (0, control_dt = {control_dt}] s, got {timestep}")
        n_sub = round(control_dt / timestep)
        if abs(n_sub * timestep - control_dt) > 1e-9 * control_dt:
            raise ValueError(f"control_dt {control_dt} s is not a multiple of the timestep {timestep} s")
        self.robot, self.world, self.dt, self.timestep, self.substeps = robot, world, control_dt, timestep, n_sub
        self.constraints = list(constraints or [])
        spec = robot_spec(robot, "MuJoCo plant")
        spec.option.timestep = timestep
        spec.option.gravity = [0.0, 0.0, -9.81]
        tau_max = robot.limits.tau_max
        for j, name in enumerate(robot.joint_names):
            act = spec.add_actuator()
            act.name, act.target = name, name
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.gainprm[0] = 1.0
            if np.isfinite(tau_max[j]) and tau_max[j] > 0:
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.ctrlrange = [-tau_max[j], tau_max[j]]
        for geom in spec.geoms:
            geom.contype, geom.conaffinity = _ROBOT_CONTYPE, _ROBOT_CONAFFINITY
        self.obstacle_names = list(world.obstacles)
        self._solid = {}
        for name, obstacle in world.obstacles.items():
            body = spec.worldbody.add_body(name=f"obstacle/{name}", mocap=True)
            kind, size, quat = obstacle_geom(mujoco, obstacle.geometry)
            self._solid[name] = kind is not None
            if kind is not None:
                body.add_geom(
                    name=f"obstacle/{name}", type=kind, size=size, quat=quat,
                    contype=_OBSTACLE_CONTYPE, conaffinity=_OBSTACLE_CONAFFINITY, rgba=[0.9, 0.2, 0.2, 0.6],
                )  # fmt: skip
        for name in self.obstacle_names:  # counts the robot's contacts with it (obstacles never touch)
            if self._solid[name]:
                spec.add_sensor(name=f"softprio/contacts/{name}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                                objtype=mujoco.mjtObj.mjOBJ_GEOM, objname=f"obstacle/{name}",
                                intprm=[1, 0, 1])  # data "found" (the count), no reduction, one slot  # fmt: skip
        self._sites: dict[str, str] = {}
        for frame in self._protected_frames():
            self._add_site(spec, frame)
        #: Per constraint: (probe geom name, safety geom name, probe radius) or None.
        self._probe_names = [self._add_probe(spec, j, c) for j, c in enumerate(self.constraints)]
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        # The data's state arrays, kept: each attribute access builds a new view (≈ 0.3 µs).
        self._qpos, self._qvel = self.data.qpos, self.data.qvel
        m = self.model
        jids = [m.joint(n).id for n in robot.joint_names]
        self._jids = jids
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self._vadr = np.array([m.jnt_dofadr[j] for j in jids])
        self._act = np.array([m.actuator(n).id for n in robot.joint_names])
        # The same, as slices where they are runs, for the per-tick reads and writes (a slice
        # selects a view: ~5x cheaper than an index array).
        self._qsel, self._vsel, self._asel = (_run_or_array(a) for a in (self._qadr, self._vadr, self._act))
        m.dof_damping[self._vadr] = robot.joint_damping
        self._mocap = [m.body_mocapid[m.body(f"obstacle/{n}").id] for n in self.obstacle_names]
        self._obstacle_geoms = [m.geom(f"obstacle/{n}").id if self._solid[n] else -1 for n in self.obstacle_names]
        self._robot_geoms = [g for g in range(m.ngeom) if not m.geom(g).name.startswith(("obstacle/", "softprio/"))]
        #: Per collision-clearance constraint: (the MuJoCo geoms of its link, the geom measured
        #: against, and what to subtract from their distance to get the margin [m]).
        self._collision_probes = [self._resolve_collision_probe(m, c) for c in self.constraints]
        self._probes = [
            None if names is None else (m.geom(names[0]).id, m.geom(names[1]).id, names[2])
            for names in self._probe_names
        ]
        self._site_ids = {frame: m.site(site).id for frame, site in self._sites.items()}
        self._contact_adr = np.array(
            [m.sensor_adr[m.sensor(f"softprio/contacts/{n}").id] for n in self.obstacle_names if self._solid[n]],
            dtype=np.int64,
        )
        self._native, reason = mujoco_native.load()
        #: How :meth:`step` runs the substeps: "compiled" (one call, :mod:`softprio.sim.mujoco_native`)
        #: or "python (why not compiled)" (the bindings' ``mj_step`` in a Python loop).
        self.stepping = reason
        self._rng = np.random.default_rng(seed)
        self.q_noise_std, self.v_noise_std = float(q_noise_std), float(v_noise_std)
        self.time = 0.0
        #: Robot-obstacle contacts in the last control period (the most at any simulation step).
        self.period_contacts = 0
        #: Joint torques MuJoCo applied in the last period [N·m] (clamped to the effort limits).
        self.applied_torque = np.zeros(robot.nv)
        #: Wall time [s] of the last period's simulation (its substeps, the obstacles' placement
        #: and the contact count), without the glue around the call.
        self.period_time = 0.0
        self.set_state(np.asarray(q0, dtype=float), np.asarray(v0, dtype=float))
        self._check_frames()

    # ------------------------------------------------------------------ construction helpers
    def _resolve_collision_probe(self, m, c: Constraint):
        """For a collision clearance: the link's MuJoCo geoms (MuJoCo collides a mesh by its
        convex hull, as softprio does) and the obstacle geom, or the constraint's safety sphere
        when it measures from the centre, with the offset that turns their distance into b − g."""
        from softprio.objectives import CollisionClearance, SelfCollisionClearance

        fn = c.function
        if isinstance(fn, SelfCollisionClearance):  # the two links' geoms against each other
            first, second = self._link_geoms(m, fn.first), self._link_geoms(m, fn.second)
            return (first, second, -c.bound) if first and second else None
        if not isinstance(fn, CollisionClearance):
            return None
        geoms = self._link_geoms(m, fn.geometry)
        if not geoms:
            return None
        if fn.from_centre:
            return geoms, [m.geom(_safety_sphere(fn.obstacle, -c.bound)).id], 0.0
        target = m.geom(f"obstacle/{fn.obstacle}").id if self._solid[fn.obstacle] else -1
        return (geoms, [target], -c.bound) if target >= 0 else None

    def _link_geoms(self, m, geometry: str) -> list[int]:
        """MuJoCo's robot geoms of the link that carries a softprio collision geometry."""
        model = self.robot.collision
        geom = model.geometry.geometryObjects[model.geometry.getGeometryId(geometry)]
        link = self.robot.model.frames[geom.parentFrame].name
        try:  # the link's own body (links on fixed joints, e.g. a hand, are bodies in MuJoCo)
            body = m.body(link).id
            geoms = [g for g in self._robot_geoms if m.geom_bodyid[g] == body]
        except KeyError:  # merged into its parent: every geom welded to the joint's body
            joint = geom.parentJoint
            weld = m.body_weldid[m.body(self._body_name(joint)).id] if joint > 0 else 0
            geoms = [g for g in self._robot_geoms if m.body_weldid[m.geom_bodyid[g]] == weld]
        return geoms

    def _body_name(self, joint: int) -> str:
        return self.spec.joint(self.robot.model.names[joint]).parent.name

    def _protected_frames(self) -> list[str]:
        frames: list[str] = []
        for c in self.constraints:
            fn = c.function
            if isinstance(fn, SegmentClearance):
                names = [fn.frame_a, fn.frame_b]
            elif isinstance(fn, Clearance):
                names = [fn.frame]
            else:
                continue
            frames += [n for n in names if n not in frames]
        return frames

    def _add_site(self, spec, frame: str) -> None:
        """A site at a Pinocchio frame: its placement relative to its parent joint, which is
        the frame of the joint's child body in a URDF-built MuJoCo model."""
        import pinocchio as pin

        model = self.robot.model
        f = model.frames[self.robot.frame_id(frame)]
        parent = spec.worldbody if f.parentJoint == 0 else spec.joint(model.names[f.parentJoint]).parent
        quat = pin.Quaternion(f.placement.rotation)
        site = parent.add_site(
            name=f"softprio/{frame}", pos=f.placement.translation.tolist(), quat=[quat.w, quat.x, quat.y, quat.z]
        )
        self._sites[frame] = site.name

    def _body_of(self, spec, frame: str):
        model = self.robot.model
        joint = model.frames[self.robot.frame_id(frame)].parentJoint
        return joint, spec.worldbody if joint == 0 else spec.joint(model.names[joint]).parent

    def _in_joint_frame(self, frame: str, joint: int, q: np.ndarray) -> np.ndarray:
        """Origin of ``frame`` in the frame of ``joint`` (the MuJoCo body's frame) at q."""
        import pinocchio as pin

        model = self.robot.model
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        return data.oMi[joint].actInv(data.oMf[self.robot.frame_id(frame)]).translation

    def _add_probe(self, spec, j: int, c: Constraint):
        """The probe and safety geoms of constraint j (None if it is not a clearance or the
        capsule spans two bodies)."""
        mujoco, fn = self._mj, c.function
        from softprio.objectives import CollisionClearance

        if isinstance(fn, CollisionClearance):  # measured from the link's own geoms (see clearances)
            if fn.from_centre:
                name = _safety_sphere(fn.obstacle, -c.bound)
                if not any(g.name == name for g in spec.geoms):
                    spec.body(f"obstacle/{fn.obstacle}").add_geom(
                        name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[-c.bound, 0, 0], group=5, mass=0.0,
                        rgba=[0.0, 0.0, 0.0, 0.0], contype=0, conaffinity=_SAFETY_CONAFFINITY,
                    )  # fmt: skip
            return None
        if not isinstance(fn, (Clearance, SegmentClearance)):
            return None
        # Collision bits that match nothing (probe 2/0, safety 0/4): no contact, yet not "visual"
        # geoms, which discardvisual would drop.
        hidden = {"group": 5, "mass": 0.0, "rgba": [0.0, 0.0, 0.0, 0.0]}
        probe_bits = {"contype": _PROBE_CONTYPE, "conaffinity": 0}
        safety_bits = {"contype": 0, "conaffinity": _SAFETY_CONAFFINITY}
        if isinstance(fn, SegmentClearance):
            joint, body = self._body_of(spec, fn.frame_a)
            lo, hi = self.robot.limits.q_min, self.robot.limits.q_max
            qs = [np.where(np.isfinite(lo) & np.isfinite(hi), lo + s * (hi - lo), s) for s in (0.2, 0.5, 0.7)]
            ends = [[self._in_joint_frame(f, joint, q) for q in qs] for f in (fn.frame_a, fn.frame_b)]
            if any(np.abs(e[0] - e[k]).max() > 1e-9 for e in ends for k in (1, 2)):
                return None  # the segment is not fixed in frame_a's body: measure it from sites
            if fn.radius <= 0 or np.linalg.norm(ends[0][0] - ends[1][0]) < 1e-9:
                return None
            fromto = [*ends[0][0], *ends[1][0]]
            body.add_geom(name=f"softprio/probe/{j}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=fromto,
                          size=[fn.radius, 0, 0], **hidden, **probe_bits)  # fmt: skip
            probe_radius = 0.0
        else:
            joint, body = self._body_of(spec, fn.frame)
            f = self.robot.model.frames[self.robot.frame_id(fn.frame)]
            body.add_geom(name=f"softprio/probe/{j}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                          pos=f.placement.translation.tolist(), size=[PROBE_RADIUS, 0, 0], **hidden,
                          **probe_bits)  # fmt: skip
            probe_radius = PROBE_RADIUS
        obstacle = spec.body(f"obstacle/{fn.obstacle}")
        obstacle.add_geom(name=f"softprio/safety/{j}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                          size=[-c.bound, 0, 0], **hidden, **safety_bits)  # fmt: skip
        return f"softprio/probe/{j}", f"softprio/safety/{j}", probe_radius

    def _check_frames(self) -> None:
        robot = self.robot
        data = robot.model.createData()
        import pinocchio as pin

        pin.framesForwardKinematics(robot.model, data, self.q)
        for frame, sid in self._site_ids.items():
            err = np.linalg.norm(self.data.site_xpos[sid] - data.oMf[robot.frame_id(frame)].translation)
            if err > FRAME_AGREEMENT:
                raise SoftprioError(
                    f"MuJoCo plant: frame {frame!r} is {err * 1000:.3f} mm away from Pinocchio's; "
                    "the URDF import placed its body differently"
                )

    # ------------------------------------------------------------------ state
    @property
    def q(self) -> np.ndarray:
        """True joint positions [rad] (Pinocchio order)."""
        return self._qpos[self._qsel].copy()

    @property
    def v(self) -> np.ndarray:
        """True joint velocities [rad/s] (Pinocchio order)."""
        return self._qvel[self._vsel].copy()

    # ------------------------------------------------------------------ the model's layout
    @property
    def qpos_indices(self) -> np.ndarray:
        """Where each robot joint's position sits in MuJoCo's ``qpos`` (Pinocchio order)."""
        return self._qadr.copy()

    @property
    def qvel_indices(self) -> np.ndarray:
        """Where each robot joint's velocity sits in MuJoCo's ``qvel`` (Pinocchio order)."""
        return self._vadr.copy()

    @property
    def mocap_ids(self) -> list[int]:
        """The mocap index of each obstacle's body, in :attr:`obstacle_names` order."""
        return list(self._mocap)

    @property
    def frame_sites(self) -> dict[str, str]:
        """Frame → the name of the MuJoCo site placed at it (the frames the constraints protect)."""
        return dict(self._sites)

    @property
    def clearance_probes(self) -> list[tuple[int, int, float] | None]:
        """Per constraint: (probe geom, safety geom, probe radius [m]) when MuJoCo measures a
        point or segment clearance by geoms of its own, else None."""
        return list(self._probes)

    @property
    def collision_probes(self) -> list[tuple[list[int], list[int], float] | None]:
        """Per constraint: (the link's geoms, the geoms measured against, the offset [m] that
        turns their distance into the margin) of a collision clearance, else None."""
        return list(self._collision_probes)

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set the joint state and update MuJoCo's kinematics (no time passes)."""
        if q.shape != (self.robot.nv,) or v.shape != (self.robot.nv,):
            raise ValueError(f"q and v must have {self.robot.nv} entries, got {q.shape} and {v.shape}")
        self.data.qpos[self._qadr], self.data.qvel[self._vadr] = q, v
        self._move_obstacles(self.time)
        self._mj.mj_forward(self.model, self.data)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint state the controller sees: the true state plus the configured noise."""
        q, v = self.q, self.v
        if self.q_noise_std > 0:
            q += self._rng.normal(0.0, self.q_noise_std, q.shape)
        if self.v_noise_std > 0:
            v += self._rng.normal(0.0, self.v_noise_std, v.shape)
        return q, v

    def _move_obstacles(self, t: float) -> None:
        """The obstacles' mocap bodies to their true positions at t [s] (static ones once)."""
        moving = getattr(self, "_moving", None)
        if moving is None:  # first call: place every obstacle, then only the moving ones
            from softprio.sim.world import StaticMotion

            motions = [self.world.obstacles[n].motion for n in self.obstacle_names]
            for motion, mid in zip(motions, self._mocap, strict=True):
                self.data.mocap_pos[mid] = motion.state(t)[0]
            self._moving = [(m, mid) for m, mid in zip(motions, self._mocap, strict=True)
                            if not isinstance(m, StaticMotion)]  # fmt: skip
            return
        for motion, mid in moving:
            self.data.mocap_pos[mid] = motion.state(t)[0]

    def _obstacle_contacts(self) -> int:
        d = self.data
        if d.ncon == 0:
            return 0
        contact, obstacles = d.contact, self._obstacle_geom_ids
        g1, g2 = contact.geom1, contact.geom2  # one array view each (an access builds one)
        return int(np.count_nonzero((g1[:, None] == obstacles).any(axis=1) | (g2[:, None] == obstacles).any(axis=1)))

    @property
    def _obstacle_geom_ids(self) -> np.ndarray:
        ids = self.__dict__.get("_obstacle_ids")
        if ids is None:
            ids = self.__dict__["_obstacle_ids"] = np.array([g for g in self._obstacle_geoms if g >= 0] or [-2])
        return ids

    # ------------------------------------------------------------------ replayed clearances
    def clearance_columns(self) -> tuple[np.ndarray, np.ndarray] | None:
        """For :meth:`clearances_at`'s columns (the constraints' margins, then the obstacles'
        mesh distances): ρ (columns, nv) [m/rad], each joint's bound on how far the column's robot
        geoms and sites move per radian (MuJoCo's own body offsets, joint anchors and geom
        bounding spheres, valid in every configuration), and the obstacle each column is measured
        to (−1: none, such as a self-collision pair); None when a joint that moves them is not a
        hinge. Columns MuJoCo does not measure get ρ = 0 (their values are NaN)."""
        m = self.model
        index = {j: i for i, j in enumerate(self._jids)}

        def point_reach(body: int, radius: float) -> np.ndarray | None:
            reach, below = np.zeros(self.robot.nv), 0.0
            while body > 0:
                for j in np.flatnonzero(m.jnt_bodyid == body).tolist():
                    if j not in index or m.jnt_type[j] != self._mj.mjtJoint.mjJNT_HINGE:
                        return None
                    i = index[j]
                    reach[i] = max(reach[i], float(np.linalg.norm(m.jnt_pos[j])) + below + radius)
                below += float(np.linalg.norm(m.body_pos[body]))
                body = int(m.body_parentid[body])
            return reach

        def geoms_reach(geoms) -> np.ndarray | None:
            out = np.zeros(self.robot.nv)
            for g in geoms:
                r = point_reach(int(m.geom_bodyid[g]), float(np.linalg.norm(m.geom_pos[g]) + m.geom_rbound[g]))
                if r is None:
                    return None
                out = np.maximum(out, r)
            return out

        def site_reach(frame: str) -> np.ndarray | None:
            sid = self._site_ids[frame]
            return point_reach(int(m.site_bodyid[sid]), float(np.linalg.norm(m.site_pos[sid])))

        from softprio.objectives import Clearance, SegmentClearance, SelfCollisionClearance

        rows, obstacles = [], []
        for j, c in enumerate(self.constraints):
            fn = c.function
            if self._probes[j] is not None:
                reach = geoms_reach([self._probes[j][0]])
            elif isinstance(fn, SegmentClearance):
                a, b = site_reach(fn.frame_a), site_reach(fn.frame_b)
                reach = None if a is None or b is None else np.maximum(a, b)
            elif isinstance(fn, Clearance):
                reach = site_reach(fn.frame)
            elif self._collision_probes[j] is not None:
                geoms, targets, _ = self._collision_probes[j]
                reach = geoms_reach(geoms)
                if reach is not None and isinstance(fn, SelfCollisionClearance):
                    other = geoms_reach(targets)
                    reach = None if other is None else reach + other
            else:
                reach = np.zeros(self.robot.nv)
            if reach is None:
                return None
            rows.append(reach)
            name = getattr(fn, "obstacle", None)
            obstacles.append(self.obstacle_names.index(name) if name in self.obstacle_names else -1)
        mesh = geoms_reach(self._robot_geoms)
        if mesh is None:
            return None
        for k in range(len(self.obstacle_names)):
            rows.append(mesh)
            obstacles.append(k)
        return np.array(rows).reshape(-1, self.robot.nv), np.array(obstacles, dtype=np.int64)

    def clearances_at(self, q: np.ndarray, t: float) -> Clearances:
        """:meth:`clearances` with the robot at joint positions ``q`` [rad] and the obstacles
        where the world has them at ``t`` [s]: MuJoCo's kinematics only (no time passes). For
        checking a run afterwards; call :meth:`end_replay` when done to restore the state."""
        d = self.data
        if "_replay" not in self.__dict__:
            self.__dict__["_replay"] = (d.qpos.copy(), d.mocap_pos.copy(), self.time)
        d.qpos[self._qsel] = q
        for name, mid in zip(self.obstacle_names, self._mocap, strict=True):
            d.mocap_pos[mid] = self.world.obstacles[name].motion.state(t)[0]
        self.time = t
        self._mj.mj_kinematics(self.model, d)
        return self.clearances()

    def end_replay(self) -> None:
        """Restore the state :meth:`clearances_at` found."""
        saved = self.__dict__.pop("_replay", None)
        if saved is not None:
            self.data.qpos[:], self.data.mocap_pos[:], self.time = saved
            self._mj.mj_kinematics(self.model, self.data)

    # ------------------------------------------------------------------ stepping
    def step(self, command: np.ndarray) -> None:
        """Apply joint torques ``command`` [N·m] for one control period (compiled when
        :attr:`stepping` says so; :meth:`step_reference` otherwise, with the same results bit
        for bit)."""
        if self._native is None:
            self.step_reference(command)
            return
        command = np.asarray(command, dtype=float)
        if command.shape != (self.robot.nv,):
            self._bad_command(command)
        fast = self.__dict__.get("_fast")
        if fast is None:
            fast = self.__dict__["_fast"] = self._fast_buffers()
        positions, applied = fast[4], fast[8]
        moving = self.__dict__["_moving"]
        if moving:  # the moving obstacles at each substep's start and at the period's end
            t = self.time
            for k in range(self.substeps + 1):
                for i, (motion, _) in enumerate(moving):
                    positions[k, i] = motion.state(t)[0]
                t += self.timestep  # accumulated as the reference's clock, for the same t
        native, model, data = self._native, self.model._address, self.data._address
        start = time.perf_counter()
        most = mujoco_native.step_period(native, model, data, self.substeps, command, *fast)
        self.period_time = time.perf_counter() - start
        if most < 0:
            self._bad_command(command)
        self.period_contacts = most
        for _ in range(self.substeps):  # the reference's additions: both clocks agree bit for bit
            self.time += self.timestep
        self.applied_torque = applied.copy()

    def _fast_buffers(self) -> tuple:
        """Arguments of the compiled period after the command, in its order: the data's arrays
        (views, valid for the data's life), the per-substep positions of the moving obstacles
        (filled before each period) and the applied torques (written by it)."""
        d = self.data
        mocap_ids = np.array([mid for _, mid in self.__dict__["_moving"]], dtype=np.int64)
        positions = np.zeros((self.substeps + 1, mocap_ids.size, 3))
        actuators = np.asarray(self._act, dtype=np.int64)
        return (d.ctrl, actuators, d.mocap_pos, mocap_ids, positions, d.sensordata, self._contact_adr,
                d.actuator_force, np.zeros(self.robot.nv))  # fmt: skip

    def _bad_command(self, command: np.ndarray) -> None:
        raise SoftprioError(f"MuJoCo plant: torque command must be {self.robot.nv} finite values, got {command}")

    def step_reference(self, command: np.ndarray) -> None:
        """:meth:`step` through the Python bindings, substep by substep (the definition the
        compiled period is checked against)."""
        command = np.asarray(command, dtype=float)
        if command.shape != (self.robot.nv,) or not np.isfinite(command).all():
            self._bad_command(command)
        mj, m, d = self._mj, self.model, self.data
        start = time.perf_counter()
        d.ctrl[self._asel] = command
        self.period_contacts = 0
        for _ in range(self.substeps):
            self._move_obstacles(self.time)
            mj.mj_step(m, d)
            self.time += self.timestep
            self.period_contacts = max(self.period_contacts, self._obstacle_contacts())
        self.applied_torque = d.actuator_force[self._asel].copy()
        self._move_obstacles(self.time)
        mj.mj_kinematics(m, d)
        self.period_time = time.perf_counter() - start

    def clearances(self) -> Clearances:
        """Clearances at the current state, from MuJoCo's kinematics and distance queries."""
        mj, m, d = self._mj, self.model, self.data
        scene = self.world.scene(self.time)
        margin = np.full(len(self.constraints), np.nan)
        fromto = np.zeros(6)
        for j, c in enumerate(self.constraints):
            fn = c.function
            if self._probes[j] is not None:  # MuJoCo's distance query: probe to safety sphere
                g_probe, g_safety, radius = self._probes[j]
                distance = mj.mj_geomDistance(m, d, g_probe, g_safety, DISTMAX, fromto)
                margin[j] = c.margin(-(distance + radius - c.bound))
            elif isinstance(fn, SegmentClearance):
                a, b = d.site_xpos[self._site_ids[fn.frame_a]], d.site_xpos[self._site_ids[fn.frame_b]]
                p_o = scene.obstacles[fn.obstacle][0]
                point, _ = closest_on_segment(a, b, p_o)
                margin[j] = c.margin(-(np.linalg.norm(point - p_o) - fn.radius))
            elif isinstance(fn, Clearance):
                p_o = scene.obstacles[fn.obstacle][0]
                margin[j] = c.margin(-np.linalg.norm(d.site_xpos[self._site_ids[fn.frame]] - p_o))
            elif self._collision_probes[j] is not None:  # the link's meshes against the obstacle / link
                geoms, targets, offset = self._collision_probes[j]
                margin[j] = (
                    min(mj.mj_geomDistance(m, d, g, t, DISTMAX, fromto) for g in geoms for t in targets) - offset
                )
        mesh = np.full(len(self.obstacle_names), np.nan)
        for k, g_obs in enumerate(self._obstacle_geoms):
            if g_obs >= 0:
                mesh[k] = min(mj.mj_geomDistance(m, d, g, g_obs, 1.0, fromto) for g in self._robot_geoms)
        return Clearances(margin, mesh)


def _run_or_array(indices: np.ndarray) -> slice | np.ndarray:
    """``indices`` as a slice when they are consecutive and increasing, else as an index array:
    both select the same entries."""
    arr = np.asarray(indices, dtype=np.int64)
    if arr.size and np.array_equal(arr, np.arange(arr[0], arr[0] + arr.size)):
        return slice(int(arr[0]), int(arr[0]) + arr.size)
    return arr
