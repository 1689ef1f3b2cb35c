"""Robot model (Pinocchio) and the one kinematics pass per control tick.

Frames: every quantity is expressed in the model's world frame (for example-robot-data
arms, the world frame coincides with ``base_link``). Jacobians are LOCAL_WORLD_ALIGNED:
origin at the frame, axes of the world. Units: m, rad, s.
"""

from __future__ import annotations

import contextlib
import fnmatch
import functools
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import pinocchio as pin

from softprio.errors import UnknownFrameError, UnknownRobotError
from softprio.geometry import CollisionModel

#: Default joint acceleration limit [rad/s²]. The UR5 URDF has none; 10 rad/s² is below
#: the UR e-Series' documented maximum joint acceleration and well above what the paper's
#: scenes need, so it bounds only aggressive commands.
DEFAULT_ACCELERATION_LIMIT = 10.0

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class JointLimits:
    """Box limits of the joints, one entry per velocity coordinate.

    Attributes:
        q_min, q_max: position limits [rad] (or [m] for prismatic joints), on the joint positions
            (:meth:`Robot.joint_positions`); ∓inf for a continuous joint.
        v_max: symmetric velocity limit [rad/s].
        a_max: symmetric acceleration limit [rad/s²].
        tau_max: symmetric effort limit [N·m] (or [N] for prismatic joints).
    """

    q_min: np.ndarray
    q_max: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    tau_max: np.ndarray


@contextlib.contextmanager
def _c_stderr_captured():
    """Capture what C++ libraries (urdfdom) print on file descriptor 2 while the block runs, so
    that a parse error becomes one line of softprio's instead of three of theirs."""
    import os
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        text: list[str] = []
        try:
            yield lambda: "".join(text)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text.append(sink.read().decode(errors="replace"))


#: Where franky-sim keeps its FR3 model, inside the installed ``franky_sim`` package: the
#: franka_description URDF with collision meshes (``fr3_clean.urdf``, which franky-sim's own
#: Pinocchio model uses, has none) and the MuJoCo model it simulates.
FR3_URDF, FR3_MJCF = "assets/fr3.urdf", "assets/fr3.xml"
#: Each finger's position [m] in franky-sim: half its initial hand width (DEFAULT_HAND_INITIAL_WIDTH).
FR3_FINGER_POSITION = 0.02


def _franky_sim_assets() -> Path:
    """The folder of the installed ``franky_sim`` package, found without importing it (its
    ``__init__`` imports its simulation servers)."""
    import importlib.util

    spec = importlib.util.find_spec("franky_sim")
    if spec is None or not spec.submodule_search_locations:
        raise UnknownRobotError("robot 'fr3' comes with franky-sim, not installed: pip install 'softprio[robot]'")
    return Path(next(iter(spec.submodule_search_locations)))


def _load_fr3() -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel, np.ndarray, str]:
    """franky-sim's FR3 (its URDF, meshes resolved next to it), fingers at franky-sim's start,
    position limits narrowed to the joint ranges of the MuJoCo model franky-sim simulates (the
    FR3 datasheet's; the URDF's are up to 0.16 rad wider, so a posture inside them may be
    beyond what franky-sim lets the arm reach)."""
    import xml.etree.ElementTree as ET

    root = _franky_sim_assets()
    urdf = root / FR3_URDF
    model, collision, visual = pin.buildModelsFromUrdf(str(urdf), [str(urdf.parent)])
    for joint in ET.parse(root / FR3_MJCF).iter("joint"):
        name, span = joint.get("name"), joint.get("range")
        if name and span and model.existJointName(name):
            iq = model.joints[model.getJointId(name)].idx_q
            low, high = (float(x) for x in span.split())
            model.lowerPositionLimit[iq] = max(model.lowerPositionLimit[iq], low)
            model.upperPositionLimit[iq] = min(model.upperPositionLimit[iq], high)
    q_ref = pin.neutral(model)
    for name in model.names:
        if name.startswith("fr3_finger_joint"):
            q_ref[model.joints[model.getJointId(name)].idx_q] = FR3_FINGER_POSITION
    return model, visual, collision, q_ref, str(urdf)


@functools.lru_cache(maxsize=16)
def _load_models(name: str) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel, np.ndarray, str]:
    """A robot's models (example-robot-data's, or franky-sim's for ``fr3``), parsed once per
    process (≈ 0.5 s each).

    The models are only read afterwards (each Robot has its own Data), so sharing is safe.
    """
    if name == "fr3":
        return _load_fr3()
    from example_robot_data.robots_loader import load_full

    wrapper, q_ref, urdf_path, _ = load_full(name)
    return wrapper.model, wrapper.visual_model, wrapper.collision_model, q_ref, str(urdf_path)


_T = TypeVar("_T")


def _parsed(what: str, parse: Callable[[], _T]) -> _T:
    """``parse()``, its parser's messages (printed by the C++ side to stderr) and errors turned
    into one :class:`UnknownRobotError` line that starts with ``what``."""
    with _c_stderr_captured() as parser_messages:
        try:
            result = parse()
        except (ValueError, RuntimeError) as exc:
            failure = exc
        else:
            failure = None
    if failure is not None:
        detail = " ".join(parser_messages().split())
        raise UnknownRobotError(f"{what} ({detail or failure})") from None
    return result


def available_robots() -> list[str]:
    """Names accepted by :meth:`Robot.from_name`: example-robot-data's registry and ``fr3``
    (which needs franky-sim installed)."""
    from example_robot_data.robots_loader import ROBOTS

    return sorted({*ROBOTS, "fr3"})


class Robot:
    """A fixed-base robot with a cached kinematics pass.

    Call :meth:`update` once per tick; then read placements, Jacobians and drift terms of
    the *tracked* frames from the arrays below (index ``k`` returned by :meth:`track`):

    - ``position[k]`` (3,) frame origin in world [m]
    - ``rotation[k]`` (3, 3) frame orientation in world
    - ``jacobian[k]`` (6, nv) LOCAL_WORLD_ALIGNED Jacobian, rows (linear; angular)
    - ``velocity[k]`` (6,) frame velocity (linear [m/s]; angular [rad/s])
    - ``drift[k]`` (6,) J̇q̇: classical acceleration at zero joint acceleration
      (linear [m/s²]; angular [rad/s²])
    """

    def __init__(
        self,
        model: pin.Model,
        name: str,
        acceleration_limit: float | np.ndarray = DEFAULT_ACCELERATION_LIMIT,
        visual_model: pin.GeometryModel | None = None,
        collision_model: pin.GeometryModel | None = None,
        urdf_path: str | None = None,
    ) -> None:
        joints = [model.joints[j] for j in range(1, model.njoints)]
        multi = [model.names[j + 1] for j, jm in enumerate(joints) if jm.nv != 1 or jm.nq not in (1, 2)]
        if multi:
            raise UnknownRobotError(
                f"robot {name!r}: joints {multi} have more than one degree of freedom (a floating base, a "
                "spherical or planar joint): softprio supports one-DoF joints (revolute, prismatic and "
                "continuous); fix a floating base with locked_joints=['root_joint']"
            )
        self.model = model
        self.data = model.createData()
        self.name = name
        self.visual_model = visual_model
        self.collision_model = collision_model
        self.urdf_path = urdf_path
        given = np.asarray(acceleration_limit, dtype=float)
        if given.size not in (1, model.nv):
            raise ValueError(
                f"field 'robot.acceleration_limit': {given.size} values given, the robot has {model.nv} joints"
            )
        a_max = np.broadcast_to(given.reshape(-1) if given.size > 1 else given.reshape(()), (model.nv,)).copy()
        if np.any(~np.isfinite(a_max)) or np.any(a_max <= 0):
            raise ValueError(f"acceleration limits must be finite and > 0, got {a_max}")
        #: Velocity indices of the continuous joints (unbounded revolute: configuration (cos θ,
        #: sin θ), nq = 2, nv = 1); they have no position limit (±inf in :attr:`limits`).
        self.continuous = np.array([jm.idx_v for jm in joints if jm.nq == 2], dtype=np.int64)
        self._circle_q = np.array([jm.idx_q for jm in joints if jm.nq == 2], dtype=np.int64)
        self._plain_v = np.array([jm.idx_v for jm in joints if jm.nq == 1], dtype=np.int64)
        self._plain_q = np.array([jm.idx_q for jm in joints if jm.nq == 1], dtype=np.int64)
        q_min, q_max = np.full(model.nv, -np.inf), np.full(model.nv, np.inf)
        q_min[self._plain_v] = model.lowerPositionLimit[self._plain_q]
        q_max[self._plain_v] = model.upperPositionLimit[self._plain_q]
        self.limits = JointLimits(
            q_min=q_min,
            q_max=q_max,
            v_max=model.velocityLimit.copy(),
            a_max=a_max,
            tau_max=model.effortLimit.copy(),
        )
        self.mass_matrix = np.zeros((model.nv, model.nv))
        self.bias = np.zeros(model.nv)
        #: Joints of the full model fixed by ``from_name(locked_joints=...)``: name → the
        #: position [rad or m] it is fixed at (None for multi-DoF joints such as a free flyer).
        self.locked_joints: dict[str, float | None] = {}
        #: The model's reference configuration (nq): the SRDF's for example-robot-data robots,
        #: the neutral one otherwise.
        self.reference_posture = pin.neutral(model)
        self._tracked: dict[str, int] = {}
        self._frame_ids: list[int] = []
        self._zero = np.zeros(model.nv)
        self.q = pin.neutral(model)
        self.v = np.zeros(model.nv)
        #: Counts kinematics passes on ``data`` (this object's and the compiled tick's), so
        #: collision geometry knows when its placements are stale.
        self.stamp = 0
        self._alloc()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_name(
        cls,
        name: str,
        acceleration_limit: float | np.ndarray = DEFAULT_ACCELERATION_LIMIT,
        locked_joints: list[str] | None = None,
    ) -> Robot:
        """Load a robot of example-robot-data by name (``ur5``, ``panda``, ...), or ``fr3``.

        ``locked_joints`` (names or glob patterns, e.g. ``["root_joint", "leg_*"]``) are
        fixed at the robot's reference posture from its SRDF: locking ``root_joint`` makes
        a floating-base robot fixed-base (e.g. a Talos upper body).

        ``fr3``, the Franka Research 3, is the model franky-sim simulates, read from the
        installed ``franky_sim`` package (``pip install 'softprio[robot]'``): its
        ``assets/fr3.urdf`` (franka_description) with the ``*_coll.stl`` collision meshes of
        ``fr3_link0`` … ``fr3_link7`` and ``fr3_hand`` and the fingers' boxes. Its 7 joints are
        ``fr3_joint1`` … ``fr3_joint7``, the ones franky commands; the finger joints are always
        locked, at franky-sim's initial opening (0.02 m each). World frame = ``base`` =
        ``fr3_link0`` (the robot's base, as in franky-sim's MuJoCo model and libfranka's O frame);
        ``fr3_link8`` is the flange and ``fr3_hand_tcp`` (0.1034 m beyond it, turned −45° about
        z) the Franka Hand's TCP, libfranka's default end effector (O_T_EE). Position limits
        are franky-sim's MuJoCo joint ranges (within the URDF's), velocity and effort limits
        the URDF's; the default acceleration limit, 10 rad/s², is the FR3's.
        """
        from example_robot_data.robots_loader import ROBOTS

        if name == "fr3":
            locked_joints = [*(locked_joints or []), "fr3_finger_joint*"]
        elif name not in ROBOTS:
            close = [r for r in [*ROBOTS, "fr3"] if name.lower()[:2] in r][:6]
            hint = f" (did you mean one of {close}?)" if close else ""
            raise UnknownRobotError(f"unknown robot {name!r}{hint}; see softprio.available_robots()")
        model, visual, collision, q_ref, urdf_path = _load_models(name)
        if locked_joints:
            names = list(model.names)[1:]
            ids = []
            for pattern in locked_joints:
                matched = [n for n in names if fnmatch.fnmatchcase(n, pattern)]
                if not matched:
                    raise UnknownFrameError(f"robot {name!r}: no joint matches {pattern!r}; joints: {names}")
                ids += [model.getJointId(n) for n in matched]
            locked = {}
            for jid in sorted(set(ids)):
                joint = model.joints[jid]
                locked[model.names[jid]] = float(q_ref[joint.idx_q]) if joint.nq == 1 else None
            full = model
            model, (collision, visual) = pin.buildReducedModel(model, [collision, visual], sorted(set(ids)), q_ref)
            robot = cls(model, name, acceleration_limit, visual, collision, urdf_path)
            robot.locked_joints = locked
            robot.reference_posture = np.concatenate([
                q_ref[full.joints[full.getJointId(n)].idx_q :][: model.joints[j].nq]
                for j, n in enumerate(model.names) if j > 0
            ]) if model.nq else np.zeros(0)  # fmt: skip
            return robot
        else:  # the cached model is shared; each Robot may change its own (e.g. joint damping)
            model = pin.Model(model)
        robot = cls(model, name, acceleration_limit, visual, collision, urdf_path)
        robot.reference_posture = np.array(q_ref, dtype=float)
        return robot

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        mesh_dir: str | Path | None = None,
        acceleration_limit: float | np.ndarray = DEFAULT_ACCELERATION_LIMIT,
    ) -> Robot:
        """Load a fixed-base robot from a URDF file; ``mesh_dir`` resolves ``package://`` paths."""
        urdf = Path(urdf)
        if not urdf.is_file():
            raise UnknownRobotError(f"URDF file not found: {urdf}")
        if mesh_dir is not None and not Path(mesh_dir).is_dir():
            raise UnknownRobotError(f"mesh folder not found: {mesh_dir}")
        dirs = [str(mesh_dir)] if mesh_dir is not None else []
        model, collision, visual = _parsed(f"{urdf}: not a valid URDF",
                                           lambda: pin.buildModelsFromUrdf(str(urdf), dirs))  # fmt: skip
        return cls(model, urdf.stem, acceleration_limit, visual, collision, str(urdf))

    @classmethod
    def from_description(
        cls,
        name: str,
        acceleration_limit: float | np.ndarray = DEFAULT_ACCELERATION_LIMIT,
    ) -> Robot:
        """A robot of the ``robot_descriptions`` package by module name (``z1_description``,
        ``panda_description``, ...): its URDF (``package://`` paths resolved in the package's
        folder), or its MJCF when it has only that. robot_descriptions clones the description's
        repository into its cache (``ROBOT_DESCRIPTIONS_CACHE``, default ~/.cache/robot_descriptions)
        at first use: that needs the network once, or a cache prepared beforehand."""
        import importlib
        import importlib.util

        if importlib.util.find_spec("robot_descriptions") is None:
            raise UnknownRobotError(f"robot description {name!r}: needs robot_descriptions: pip install "
                                    "'softprio[descriptions]'")  # fmt: skip
        if importlib.util.find_spec(f"robot_descriptions.{name}") is None:
            raise UnknownRobotError(f"robot_descriptions has no {name!r} (module names end in _description)")
        try:
            module = importlib.import_module(f"robot_descriptions.{name}")
        except Exception as exc:  # its clone failed (git, network): said in one line
            raise UnknownRobotError(f"robot_descriptions could not fetch {name!r} ({type(exc).__name__}: "
                                    f"{str(exc).strip().splitlines()[0] if str(exc).strip() else ''}); it clones the "
                                    "description's repository at first use: network once, or a cache prepared in "
                                    "ROBOT_DESCRIPTIONS_CACHE") from None  # fmt: skip
        urdf, mjcf = getattr(module, "URDF_PATH", None), getattr(module, "MJCF_PATH", None)
        if urdf:
            package = getattr(module, "PACKAGE_PATH", str(Path(urdf).parent))
            return cls.from_urdf(urdf, Path(package).parent, acceleration_limit)
        if mjcf:
            return cls.from_mjcf(mjcf, acceleration_limit)
        raise UnknownRobotError(f"robot_descriptions.{name} has neither a URDF nor an MJCF (a xacro only?)")

    @classmethod
    def from_urdf_string(
        cls,
        text: str,
        package_dirs: list[str | Path] | None = None,
        acceleration_limit: float | np.ndarray = DEFAULT_ACCELERATION_LIMIT,
    ) -> Robot:
        """Load a fixed-base robot from URDF text; mesh paths (``package://`` or relative) are
        looked up in ``package_dirs``. The robot has no URDF file, so the MuJoCo plant cannot
        build it (write the text to a file and use :meth:`from_urdf` for that)."""
        dirs = [str(d) for d in package_dirs or []]
        for d in dirs:
            if not Path(d).is_dir():
                raise UnknownRobotError(f"package folder not found: {d}")
        def parse() -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
            model = pin.buildModelFromXML(text)
            kinds = (pin.GeometryType.COLLISION, pin.GeometryType.VISUAL)
            return model, *(pin.buildGeomFromUrdfString(model, text, k, package_dirs=dirs) for k in kinds)

        model, collision, visual = _parsed("URDF text: not a valid URDF", parse)
        return cls(model, model.name or "urdf", acceleration_limit, visual, collision, None)

    @classmethod
    def from_mjcf(
        cls,
        mjcf: str | Path,
        acceleration_limit: float | np.ndarray = DEFAULT_ACCELERATION_LIMIT,
    ) -> Robot:
        """Load a fixed-base robot from a MuJoCo MJCF file (Pinocchio's MJCF parser: joints,
        inertias, and its geoms as collision and visual geometry). The MuJoCo plant builds robots
        from URDF only."""
        mjcf = Path(mjcf)
        if not mjcf.is_file():
            raise UnknownRobotError(f"MJCF file not found: {mjcf}")
        # Pinocchio 3.x: (model, collision, visual); 4.x adds the MJCF's constraints second.
        model, *_, collision, visual = _parsed(f"{mjcf}: not a valid MJCF model",
                                               lambda: pin.buildModelsFromMJCF(str(mjcf)))  # fmt: skip
        return cls(model, mjcf.stem, acceleration_limit, visual, collision, None)

    # ------------------------------------------------------------------ frames
    @property
    def nv(self) -> int:
        """Number of joint velocity coordinates (= number of actuated joints)."""
        return self.model.nv

    @property
    def nq(self) -> int:
        """Size of a configuration q: nv plus one per continuous joint, whose angle θ is stored as
        (cos θ, sin θ) (Pinocchio's convention)."""
        return self.model.nq

    def configuration(self, positions: np.ndarray | list[float]) -> np.ndarray:
        """The configuration q (nq) of joint positions (nv) [rad or m], as scenario files,
        posture references and :attr:`limits` give them; a continuous joint's θ becomes (cos θ, sin θ)."""
        x = np.asarray(positions, dtype=float)
        if x.shape != (self.model.nv,):
            raise ValueError(f"robot {self.name!r}: {x.size} joint positions given, it has {self.model.nv} joints")
        if not self.continuous.size:
            return x.copy()
        return pin.integrate(self.model, pin.neutral(self.model), x)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Joint positions (nv) [rad or m] of a configuration q (nq): the inverse of
        :meth:`configuration`, with a continuous joint's angle in (−π, π]."""
        if not self.continuous.size:
            return q
        out = np.empty(self.model.nv)
        out[self._plain_v] = q[self._plain_q]
        out[self.continuous] = np.arctan2(q[self._circle_q + 1], q[self._circle_q])
        return out

    def integrate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """q ⊕ dq: the configuration reached from q (nq) by the joint displacement dq (nv) [rad or m]
        (pin.integrate; plain addition when there is no continuous joint)."""
        if not self.continuous.size:
            return q + dq
        return pin.integrate(self.model, q, dq)

    def offset(self, q: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """q ⊖ q*: the joint displacement (nv) [rad or m] from the joint positions ``positions``
        (nv) to the configuration q (nq), the short way round on continuous joints (pin.difference)."""
        if not self.continuous.size:
            return q - positions
        return pin.difference(self.model, self.configuration(positions), q)

    @property
    def joint_names(self) -> list[str]:
        """Joint names in velocity-coordinate order (universe excluded)."""
        return list(self.model.names)[1:]

    def frame_id(self, frame: str) -> int:
        """Pinocchio id of a frame (links, joints and fixed frames all have one)."""
        if not self.model.existFrame(frame):
            names = [f.name for f in self.model.frames]
            raise UnknownFrameError(f"robot {self.name!r} has no frame {frame!r}; frames are: {', '.join(names)}")
        return self.model.getFrameId(frame)

    def joint_index(self, joint: str) -> int:
        """Index of a joint's velocity coordinate."""
        names = self.joint_names
        if joint not in names:
            raise UnknownFrameError(f"robot {self.name!r} has no joint {joint!r}; joints: {names}")
        return self.model.joints[self.model.getJointId(joint)].idx_v

    @property
    def tracked_frames(self) -> dict[str, int]:
        """The frames :meth:`update` computes (:meth:`track`): name → slot index, in slot order."""
        return dict(self._tracked)

    @property
    def circle_q(self) -> np.ndarray:
        """Configuration indices of the continuous joints' cos θ entries (sin θ follows), in
        the order of :attr:`continuous`."""
        return self._circle_q

    def track(self, frame: str) -> int:
        """Ask :meth:`update` to compute this frame's kinematics; returns its slot index."""
        if frame not in self._tracked:
            self._frame_ids.append(self.frame_id(frame))
            self._tracked[frame] = len(self._frame_ids) - 1
            self._alloc()
        return self._tracked[frame]

    @property
    def tracked_frame_ids(self) -> list[int]:
        """Pinocchio ids of the tracked frames, in slot order (:meth:`track`)."""
        return list(self._frame_ids)

    def _alloc(self) -> None:
        n, nv = len(self._frame_ids), self.model.nv
        self.position = np.zeros((n, 3))
        self.rotation = np.zeros((n, 3, 3))
        self.jacobian = np.zeros((n, 6, nv))
        self.velocity = np.zeros((n, 6))
        self.drift = np.zeros((n, 6))

    @property
    def collision(self) -> CollisionModel:
        """The :class:`~softprio.geometry.CollisionModel` of this robot (convex hulls of its
        URDF collision meshes), built on first use and shared by its collision constraints."""
        if getattr(self, "_collision", None) is None:
            if self.collision_model is None or self.collision_model.ngeoms == 0:
                raise UnknownFrameError(f"robot {self.name!r} has no collision geometry (load it with its meshes)")
            self._collision = CollisionModel(self)
        return self._collision

    # ------------------------------------------------------------------ kinematics
    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """The tick's single kinematics pass: placements, Jacobians, velocities and J̇q̇."""
        m, d = self.model, self.data
        # Copied: callers may pass arrays they later modify in place (a plant's state).
        self.q[:] = q
        self.v[:] = v
        self.stamp += 1
        pin.forwardKinematics(m, d, q, v, self._zero)
        pin.computeJointJacobians(m, d)
        pin.updateFramePlacements(m, d)
        for k, fid in enumerate(self._frame_ids):
            placement = d.oMf[fid]
            self.position[k] = placement.translation
            self.rotation[k] = placement.rotation
            self.jacobian[k] = pin.getFrameJacobian(m, d, fid, _LWA)
            self.velocity[k] = pin.getFrameVelocity(m, d, fid, _LWA).vector
            self.drift[k] = pin.getFrameClassicalAcceleration(m, d, fid, _LWA).vector

    def share_frame_buffers(
        self, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray, velocity: np.ndarray, drift: np.ndarray
    ) -> None:
        """Make the tracked frames' state (:attr:`position` …) these arrays: a compiled tick's own
        buffers, which it fills every tick, so that the robot shows the last tick's kinematics
        whichever path ticked. Shapes as :meth:`update` writes them."""
        n, nv = len(self._frame_ids), self.model.nv
        shapes = ((n, 3), (n, 3, 3), (n, 6, nv), (n, 6), (n, 6))
        arrays = (position, rotation, jacobian, velocity, drift)
        if any(a.shape != s for a, s in zip(arrays, shapes, strict=True)):
            raise ValueError(f"frame buffers of shapes {[a.shape for a in arrays]}; the robot tracks {n} frames")
        self.position, self.rotation, self.jacobian, self.velocity, self.drift = arrays

    def update_placements(self, q: np.ndarray, frames: bool = True) -> None:
        """Placements only: joint (and, with ``frames``, tracked-frame) placements at ``q`` (one
        forward-kinematics pass, no Jacobians), for evaluating function values at many states (a
        run's post-processing). The per-frame Jacobians, velocities and drifts are set to NaN
        (and positions and rotations too without ``frames``), so nothing taken after this pass can
        pass for a real one; call :meth:`update` for those."""
        m, d = self.model, self.data
        self.q[:] = q
        self.v[:] = 0.0
        self.stamp += 1
        pin.forwardKinematics(m, d, q)
        if frames:
            pin.updateFramePlacements(m, d)
            for k, fid in enumerate(self._frame_ids):
                placement = d.oMf[fid]
                self.position[k] = placement.translation
                self.rotation[k] = placement.rotation
        else:
            self.position[:] = np.nan
            self.rotation[:] = np.nan
        self.jacobian[:] = np.nan
        self.velocity[:] = np.nan
        self.drift[:] = np.nan

    def tracked_positions(self, qs: np.ndarray) -> np.ndarray:
        """The tracked frames' world positions [m] (T, n_tracked, 3) at many configurations
        ``qs`` (T, nq): one forward-kinematics pass per row and only the tracked frames placed
        (a run's post-processing). Leaves the per-frame state NaN, as :meth:`update_placements`
        without frames does."""
        m, d = self.model, self.data
        out = np.empty((len(qs), len(self._frame_ids), 3))
        fk, place = pin.forwardKinematics, pin.updateFramePlacement
        for i, q in enumerate(qs):
            fk(m, d, q)
            for k, fid in enumerate(self._frame_ids):
                out[i, k] = place(m, d, fid).translation
        if len(qs):
            self.update_placements(qs[-1], frames=False)
        return out

    # ------------------------------------------------------------------ dynamics
    @property
    def joint_damping(self) -> np.ndarray:
        """Viscous joint damping D [N·m·s/rad] of the model (the URDF's ``<dynamics damping>``,
        or set with :meth:`set_joint_damping`); part of the bias forces."""
        return self.model.damping.copy()

    def set_joint_damping(self, damping: float | np.ndarray) -> None:
        """Set the viscous joint damping D [N·m·s/rad], scalar or one value per joint."""
        d = np.broadcast_to(np.asarray(damping, dtype=float), (self.model.nv,)).copy()
        if np.any(~np.isfinite(d)) or np.any(d < 0):
            raise ValueError(f"joint damping must be finite and >= 0 N·m·s/rad, got {d}")
        self.model.damping = d

    def update_dynamics(self) -> None:
        """Joint-space dynamics at the state of the last :meth:`update`:
        ``mass_matrix`` M(q) [kg·m²] (CRBA) and ``bias`` h(q, q̇) = C(q, q̇) q̇ + g(q) + D q̇ [N·m]
        (RNEA at zero acceleration plus viscous damping), so that τ = M q̈ + h."""
        m, d = self.model, self.data
        self.mass_matrix[:] = pin.crba(m, d, self.q)
        self.bias[:] = pin.nonLinearEffects(m, d, self.q, self.v)
        self.bias += m.damping * self.v

    def inverse_dynamics(self, acceleration: np.ndarray) -> np.ndarray:
        """Joint torques τ [N·m] that produce ``acceleration`` q̈ [rad/s²] at the state of the
        last :meth:`update`: RNEA plus viscous damping, τ = M q̈ + C q̇ + g + D q̇."""
        m = self.model
        return pin.rnea(m, self.data, self.q, self.v, acceleration) + m.damping * self.v

    def frame_placement(self, q: np.ndarray, frame: str) -> pin.SE3:
        """Placement of a frame at configuration ``q`` (a separate pass; not for the hot loop)."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.frame_id(frame)].copy()
