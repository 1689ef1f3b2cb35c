"""Scenario file schema (YAML), validated on load; unknown keys are errors.

Units: positions m, angles rad, times s, rates Hz, gains 1/s (k_p 1/s², k_d 1/s at
acceleration level; k_p 1/s at velocity level). Frames: the robot's world frame.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]

#: Longest episode accepted, in control ticks (an hour at 1 kHz): beyond it the preallocated
#: run arrays would no longer fit a workstation's memory.
MAX_TICKS = 3_600_000


class Strict(BaseModel):
    """Base: unknown fields are rejected, so a typo is named in the error; numbers must be
    finite (no NaN or inf anywhere); and types are strict: true/false or a quoted string is not
    accepted where a number is (an integer is, where a float is expected)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


# ----------------------------------------------------------------------------- robot
class RobotSpec(Strict):
    """One of ``name`` (example-robot-data, or fr3), ``urdf`` (a file, + optional ``mesh_dir``),
    ``urdf_string`` (URDF text, meshes looked up in ``mesh_dir``) or ``mjcf`` (a MuJoCo file)."""

    name: str | None = "ur5"
    urdf: str | None = None
    urdf_string: str | None = Field(None, description="URDF text (its meshes looked up in mesh_dir)")
    mjcf: str | None = Field(None, description="a MuJoCo MJCF file (kinematic plant only)")
    description: str | None = Field(
        None, description="a robot_descriptions module, e.g. z1_description (cloned into its cache at first use)"
    )
    mesh_dir: str | None = None
    acceleration_limit: float | list[float] = Field(10.0, description="[rad/s²]")
    locked_joints: list[str] = Field(
        [], description="joints (or glob patterns) fixed at the SRDF reference posture; root_joint = fixed base"
    )
    joint_damping: float | list[float] | None = Field(
        None, description="viscous joint damping [N·m·s/rad]; null = the URDF's; used by inverse dynamics and MuJoCo"
    )

    @model_validator(mode="after")
    def _one_source(self) -> RobotSpec:
        files = [k for k in ("urdf", "urdf_string", "mjcf", "description") if getattr(self, k) is not None]
        if len(files) > 1:
            raise ValueError(f"give one robot source, not {' and '.join(files)}")
        if files:
            self.name = None
        if self.name is None and not files:
            raise ValueError("give robot.name, robot.urdf, robot.urdf_string, robot.mjcf or robot.description")
        return self


class ControlSpec(Strict):
    level: Literal["acceleration", "velocity", "torque"] = Field(
        "acceleration", description="command: joint accelerations, velocities or torques (torque needs plant mujoco)"
    )
    dt: float = Field(0.01, gt=0, description="control period [s]")
    duration: float = Field(8.0, gt=0, description="episode length [s]")

    @field_validator("duration")
    @classmethod
    def _ticks(cls, duration: float, info: ValidationInfo) -> float:
        """dt must divide the duration into at least one and at most MAX_TICKS ticks (named on
        control.duration, where the fix usually is)."""
        dt = info.data.get("dt")
        if dt is None:
            return duration
        ticks = duration / dt
        if ticks < 1:
            raise ValueError(f"control.dt = {dt} s is longer than the duration {duration} s: no tick would run")
        if ticks > MAX_TICKS:
            raise ValueError(f"{duration:g} s / control.dt = {ticks:.3g} ticks; at most {MAX_TICKS} are accepted")
        if abs(ticks - round(ticks)) > 1e-6 * ticks:
            raise ValueError(f"control.dt = {dt} s does not divide {duration} s")
        return duration

    implementation: Literal["auto", "compiled", "reference"] = Field(
        "auto", description="compiled tick (Numba) or the plain reference; auto = compiled where supported"
    )
    singular_damping: float = Field(
        0.0, ge=0, description="λ_max of the tasks' variable damping near singularities (0 = fixed damping)"
    )
    singular_threshold: float = Field(
        0.15, gt=0, description="smallest singular value of a task Jacobian below which damping grows"
    )


class PlantSpec(Strict):
    """What the command drives: an exact kinematic integrator or MuJoCo rigid-body physics."""

    type: Literal["kinematic", "mujoco"] = "kinematic"
    timestep: float = Field(0.001, gt=0, le=0.01, description="MuJoCo simulation step [s]; divides control.dt")
    q_noise_std: float = Field(0.0, ge=0, description="MuJoCo: noise of the measured joint positions [rad]")
    v_noise_std: float = Field(0.0, ge=0, description="MuJoCo: noise of the measured joint velocities [rad/s]")


class StartSpec(Strict):
    q: list[float]
    v: list[float] | None = None


# ----------------------------------------------------------------------------- world
class StaticSpec(Strict):
    type: Literal["static"]
    position: Vec3


class LinearSpec(Strict):
    type: Literal["linear"]
    position: Vec3
    velocity: Vec3

    @model_validator(mode="after")
    def _speed(self) -> LinearSpec:
        with np.errstate(over="ignore"):
            speed = float(np.linalg.norm(self.velocity))
        if not np.isfinite(speed):
            raise ValueError(f"velocity {self.velocity} m/s: its speed overflows; give finite components a motion "
                             "can have")  # fmt: skip
        return self


class CircularSpec(Strict):
    type: Literal["circular"]
    center: Vec3
    radius: float = Field(gt=0)
    rate: float
    normal: Vec3 = [0.0, 0.0, 1.0]
    phase: float = 0.0

    @model_validator(mode="after")
    def _normal(self) -> CircularSpec:
        if not float(np.linalg.norm(self.normal)) > 1e-12:
            raise ValueError(f"normal {self.normal} has no direction: give the circle's axis as a nonzero vector")
        speed = self.radius * abs(self.rate)
        if not np.isfinite(speed):
            raise ValueError(f"radius × rate = {speed} m/s is not a speed an obstacle can have")
        return self


class RandomWalkSpec(Strict):
    type: Literal["random_walk"]
    start: Vec3
    low: Vec3
    high: Vec3
    speed: float = Field(gt=0, description="[m/s]")
    pause: float = Field(0.0, ge=0)
    seed: int | None = Field(None, ge=0, description="default: derived from the scenario seed")


MotionSpec = Annotated[Union[StaticSpec, LinearSpec, CircularSpec, RandomWalkSpec], Field(discriminator="type")]


class TargetSpec(Strict):
    motion: MotionSpec


class ObstacleSpec(Strict):
    motion: MotionSpec
    shape: Literal["sphere", "box", "capsule", "cylinder", "plane"] = Field(
        "sphere", description="geometry of collision constraints, drawing and physics; the motion moves its centre"
    )
    radius: float = Field(0.05, ge=0, description="[m] sphere, capsule, cylinder")
    size: Vec3 | None = Field(None, description="box full extents along its x, y, z [m]")
    length: float | None = Field(None, gt=0, description="capsule / cylinder length along its z [m]")
    rpy: Vec3 = Field([0.0, 0.0, 0.0], description="fixed orientation in world, roll-pitch-yaw [rad]; plane: +z out")

    @model_validator(mode="after")
    def _shape(self) -> ObstacleSpec:
        if self.shape == "box" and self.size is None:
            raise ValueError("a box needs size: [x, y, z] full extents [m]")
        if self.shape == "box" and min(self.size) <= 0:  # type: ignore[arg-type]
            raise ValueError("box size entries must be > 0 m")
        if self.shape in ("capsule", "cylinder") and (self.length is None or self.radius <= 0):
            raise ValueError(f"a {self.shape} needs radius > 0 and length [m]")
        if self.shape != "box" and self.size is not None:
            raise ValueError(f"size is for boxes; a {self.shape} has radius/length")
        return self


class WorldSpec(Strict):
    targets: dict[str, TargetSpec] = {}
    obstacles: dict[str, ObstacleSpec] = {}


class CameraIntrinsicsSpec(Strict):
    """The pinhole model: either ``fovy`` (square pixels, centred principal point, no
    distortion: a rendered camera) or ``fx, fy, cx, cy`` [px] (and ``distortion``, OpenCV's
    k1 k2 p1 p2 [k3]) as a calibration gives them."""

    width: int = Field(640, gt=0, description="[px]")
    height: int = Field(480, gt=0, description="[px]")
    fovy: float | None = Field(None, gt=0, lt=180, description="[deg] vertical field of view")
    fx: float | None = Field(None, gt=0, description="[px]")
    fy: float | None = Field(None, gt=0, description="[px]")
    cx: float | None = Field(None, description="[px] (integer = a pixel's centre)")
    cy: float | None = Field(None, description="[px]")
    distortion: list[float] = Field([], max_length=14, description="OpenCV's distortion coefficients")

    @model_validator(mode="after")
    def _one_model(self) -> CameraIntrinsicsSpec:
        pinhole = [self.fx, self.fy, self.cx, self.cy]
        if self.fovy is None and None in pinhole:
            raise ValueError("camera intrinsics: give fovy, or all of fx, fy, cx, cy")
        if self.fovy is not None and any(v is not None for v in pinhole):
            raise ValueError("camera intrinsics: give fovy or fx, fy, cx, cy, not both")
        return self


class CameraMountSpec(Strict):
    """Where the camera is: its optical centre at ``position`` [m] in ``parent`` (``world`` or a
    robot frame, e.g. the flange), looking at ``look_at`` [m] (same frame) with the image's up
    near ``up``, or oriented by ``rotation`` (3×3, parent ← optical frame: z forward, x right,
    y down)."""

    parent: str = "world"
    position: Vec3
    look_at: Vec3 | None = None
    up: Vec3 = [0.0, 0.0, 1.0]
    rotation: list[Vec3] | None = Field(None, min_length=3, max_length=3)

    @model_validator(mode="after")
    def _one_orientation(self) -> CameraMountSpec:
        if (self.look_at is None) == (self.rotation is None):
            raise ValueError("camera mount: give look_at or rotation (one of them)")
        return self


class MarkerSpec(Strict):
    """A marker fixed to an obstacle or a target (give one of them)."""

    id: int = Field(ge=0, description="the marker's id in the dictionary")
    obstacle: str | None = None
    target: str | None = None
    size: float = Field(gt=0, description="[m] side of the marker's black square")
    offset: Vec3 = Field([0.0, 0.0, 0.0], description="[m] the bound point in the marker's frame (z out of its face)")
    facing: Vec3 | None = Field(
        None, description="the marker's face direction [world], printed upright: a known mounting, which places the "
        "offset; null = measured (rendered facing the camera at t = 0)"
    )
    max_speed: float = Field(0.25, ge=0, description="[m/s] fastest the bound body moves (unseen clearance growth)")

    @model_validator(mode="after")
    def _one_body(self) -> MarkerSpec:
        if (self.obstacle is None) == (self.target is None):
            raise ValueError(f"marker {self.id}: give obstacle or target (one of them)")
        return self


class BlindSpec(Strict):
    """What happens to what the camera has not seen for a while (ages [s] since the last sighting)."""

    hold_age: float = Field(0.1, gt=0, description="[s] an older obstacle's clearances grow by max_speed × age")
    stop_age: float = Field(0.5, gt=0, description="[s] an older obstacle makes the arm brake to rest and hold")
    target_stop_age: float = Field(0.5, gt=0, description="[s] an older target stops the approach")
    step: float = Field(0.01, gt=0, description="[s] how finely the inflation follows the age")
    hold: Literal["retreat", "brake"] = Field(
        "retreat", description="holding: targets frozen with the inflated rows in force (retreat) or a dead stop"
    )


class CameraSpec(Strict):
    """A camera that finds the obstacles and targets by their markers (``sensor.latency``:
    exposure to measurement). Sources: ``render`` (MuJoCo draws each frame from the world and the
    robot, at ``sensor.rate``), ``folder`` (an image folder with ``timestamps.csv``), ``video``
    (a video file, frame times from its FPS or ``timestamps``), ``device`` (a live
    ``cv2.VideoCapture`` device or URL, robot and plant connections only)."""

    source: Literal["render", "folder", "video", "device"] = "render"
    path: str | None = Field(None, description="the image folder (folder) or video file (video)")
    timestamps: str | None = Field(None, description="a video's frame,timestamp CSV (default: from its FPS)")
    device: int | str = Field(0, description="device index or URL (device)")
    max_reprojection_px: float = Field(1.0, gt=0, description="[px] detections further from a square are rejected")
    dictionary: str = Field("4X4_50", description="ArUco dictionary, e.g. 4X4_50")
    intrinsics: CameraIntrinsicsSpec = CameraIntrinsicsSpec(fovy=58.0)
    mount: CameraMountSpec
    markers: list[MarkerSpec] = Field(min_length=1)
    blind: BlindSpec = BlindSpec()

    @model_validator(mode="after")
    def _source_needs(self) -> CameraSpec:
        if self.source in ("folder", "video") and not self.path:
            raise ValueError(f"camera source {self.source} needs path")
        return self


class SensorSpec(Strict):
    rate: float | None = Field(None, gt=0, description="[Hz]; null = every tick")
    noise_std: float = Field(0.0, ge=0, description="[m] per axis")
    latency: float = Field(0.0, ge=0, description="[s]")
    estimator: Literal["last", "linear_fit"] = Field(
        "last", description="last sample + finite differences (paper) or a latency-compensating line fit"
    )
    window: int = Field(6, ge=2, description="samples in the linear_fit estimator")
    camera: CameraSpec | None = Field(None, description="measure through marker images instead of the numeric model")

    @model_validator(mode="after")
    def _camera(self) -> SensorSpec:
        if self.camera is not None:
            if self.noise_std > 0:
                raise ValueError("sensor.noise_std must be 0 with a camera: the images make the noise")
            if self.rate is None:
                self.rate = 30.0
        return self


# ----------------------------------------------------------------------------- tasks
class TaskBase(Strict):
    name: str
    kp: float = Field(25.0, ge=0)
    kd: float = Field(10.0, ge=0)
    damping: float = Field(1e-2, ge=0, description="damped least squares λ")


class FramePositionSpec(TaskBase):
    type: Literal["frame_position"]
    frame: str
    target: str


class AxisAlignmentTaskSpec(TaskBase):
    type: Literal["axis_alignment"]
    frame: str
    axis: Literal["x", "y", "z"]
    direction: Vec3


class OrientationSpec(TaskBase):
    type: Literal["orientation"]
    frame: str
    rpy: Vec3 = Field(description="target roll-pitch-yaw in world [rad]")


class PoseSpec(TaskBase):
    """SE(3): the frame's origin to a target and its orientation to ``rpy``, in one column."""

    type: Literal["pose"]
    frame: str
    target: str = Field(description="the target the frame's origin goes to")
    rpy: Vec3 = Field(description="target roll-pitch-yaw in world [rad]")


class GazeSpec(TaskBase):
    type: Literal["gaze"]
    frame: str = Field(description="the camera frame")
    axis: Literal["x", "y", "z"] = Field("z", description="its optical axis")
    target: str = Field(description="the target to look at")


class PostureSpec(TaskBase):
    type: Literal["posture"]
    q: list[float]
    mask: list[bool] | None = None


class RepulsionSpec(TaskBase):
    type: Literal["repulsion"]
    frame: str
    obstacle: str
    distance: float = Field(gt=0, description="activation distance [m]")


class DampingSpec(Strict):
    type: Literal["damping"]
    name: str
    kd: float = Field(10.0, ge=0)


TaskSpec = Annotated[
    Union[
        FramePositionSpec,
        AxisAlignmentTaskSpec,
        OrientationSpec,
        PoseSpec,
        GazeSpec,
        PostureSpec,
        RepulsionSpec,
        DampingSpec,
    ],
    Field(discriminator="type"),
]


# ----------------------------------------------------------------------------- g functions
class TargetDistanceSpec(Strict):
    type: Literal["target_distance"]
    frame: str
    target: str
    form: Literal["norm", "half_squared"] = "norm"


class AxisAlignmentSpec(Strict):
    type: Literal["axis_alignment"]
    frame: str
    axis: Literal["x", "y", "z"]
    direction: Vec3


class GazeAlignmentSpec(Strict):
    type: Literal["gaze_alignment"]
    frame: str = Field(description="the camera frame")
    axis: Literal["x", "y", "z"] = "z"
    target: str


class ClearanceSpec(Strict):
    type: Literal["clearance"]
    frame: str
    obstacle: str


class SegmentClearanceSpec(Strict):
    type: Literal["segment_clearance"]
    frame_a: str
    frame_b: str
    obstacle: str
    radius: float = Field(0.0, ge=0, description="capsule radius of the link [m]")


class ObjectiveTerm(Strict):
    """The weight and shaping of an objective term (softprio.objectives.Objective)."""

    weight: float = Field(1.0, ge=0, description="ε")
    tolerance: float = Field(
        0.0,
        ge=0,
        description="τ, in g's units ([m] for target_distance): Huber shaping, the term's pull fades "
        "linearly over its last τ of error (0 = unshaped, the paper)",
    )


class ObjectiveTargetDistance(TargetDistanceSpec, ObjectiveTerm):
    pass


class ObjectiveAxisAlignment(AxisAlignmentSpec, ObjectiveTerm):
    pass


class PoseDistanceSpec(Strict):
    """g = ‖p − p*‖ + ρθ (or its half-squared form): position and orientation to an SE(3) target."""

    type: Literal["pose_distance"]
    frame: str
    target: str = Field(description="the target point p*")
    rpy: Vec3 | None = Field(
        None, description="target roll-pitch-yaw in world [rad]; leave out to follow the pose task of this frame"
    )
    angle_scale: float = Field(
        0.1, gt=0, description="ρ [m/rad]: the length one radian of orientation error counts for"
    )
    form: Literal["norm", "half_squared"] = "norm"


class ObjectivePoseDistance(PoseDistanceSpec, ObjectiveTerm):
    pass


class ObjectiveGazeAlignment(GazeAlignmentSpec, ObjectiveTerm):
    pass


ObjectiveSpec = Annotated[
    Union[ObjectiveTargetDistance, ObjectiveAxisAlignment, ObjectiveGazeAlignment, ObjectivePoseDistance],
    Field(discriminator="type"),
]


class ConstraintFields(Strict):
    kind: Literal["inequality", "equality"] = "inequality"
    gain: float = Field(4.0, gt=0, description="k [1/s]")
    bound: float | None = None
    inflation: float = Field(0.0, ge=0, description="enforce b − inflation (sensing errors); report against b")


class ConstraintClearance(ClearanceSpec, ConstraintFields):
    safety_distance: float | None = Field(None, gt=0, description="[m]; sets bound = −d")

    @model_validator(mode="after")
    def _bound(self) -> ConstraintClearance:
        if self.bound is None and self.safety_distance is None:
            raise ValueError("give safety_distance (or bound = -safety_distance)")
        if self.safety_distance is None:
            self.safety_distance = -float(self.bound)  # type: ignore[arg-type]
        if self.bound is None:
            self.bound = -float(self.safety_distance)
        if not np.isclose(self.bound, -self.safety_distance) or self.safety_distance <= 0:
            raise ValueError("bound must equal -safety_distance (and safety_distance > 0)")
        return self


class BoundRequired(ConstraintFields):
    """Constraint fields where the bound b has no default (it is not a safety distance)."""

    @model_validator(mode="after")
    def _bound(self) -> BoundRequired:
        if self.bound is None:
            raise ValueError("bound is required")
        return self


class ConstraintSegmentClearance(SegmentClearanceSpec, ConstraintFields):
    safety_distance: float = Field(gt=0, description="[m] from the obstacle centre to the capsule surface")

    @model_validator(mode="after")
    def _bound(self) -> ConstraintSegmentClearance:
        if self.bound is not None and not np.isclose(self.bound, -self.safety_distance):
            raise ValueError("bound must equal -safety_distance")
        self.bound = -self.safety_distance
        return self


class ConstraintTargetDistance(TargetDistanceSpec, BoundRequired):
    pass


class CollisionFields(ConstraintFields):
    safety_distance: float = Field(gt=0, description="[m] between the geometries' surfaces (see measure_from)")
    activation: float | None = Field(
        None, gt=0, description="[m] rows with a larger margin leave the QP; null = v/k + v·dt for v = 1 m/s"
    )

    @model_validator(mode="after")
    def _bound(self) -> CollisionFields:
        if self.kind != "inequality":
            raise ValueError("collision constraints are inequalities")
        if self.bound is not None and not np.isclose(self.bound, -self.safety_distance):
            raise ValueError("bound must equal -safety_distance")
        self.bound = -self.safety_distance
        return self


class ConstraintCollisionClearance(CollisionFields):
    """One row per selected robot collision geometry (convex hull of its URDF mesh)."""

    @model_validator(mode="before")
    @classmethod
    def _convention(cls, raw: object) -> object:
        # The same safety distance means different things from a centre and from a surface (a
        # 5 cm ball: 5 cm apart), so the scene says which; no default to rely on unawares.
        if isinstance(raw, dict) and "measure_from" not in raw:
            raise ValueError(
                "say where safety_distance is measured from: measure_from: centre (from the obstacle's centre, "
                "as clearance and segment_clearance measure it) or measure_from: surface (from its shape)"
            )
        return raw

    type: Literal["collision_clearance"]
    links: list[str] | Literal["all"] = Field(
        "all", description="collision geometry names or glob patterns (e.g. wrist_*), or all"
    )
    obstacle: str
    measure_from: Literal["surface", "centre"] = Field(
        description="required: the obstacle's surface (its shape), or its centre (a point, as clearance and "
        "segment_clearance measure it)"
    )
    separation_time: float = Field(
        0.0,
        ge=0,
        description="[s] T: the kept distance grows by T·‖v_o‖ with the obstacle's measured speed [m/s] "
        "(speed and separation monitoring); 0 = a fixed safety distance",
    )


class ConstraintSelfCollision(CollisionFields):
    """One row per pair of the robot's collision geometries."""

    type: Literal["self_collision"]
    pairs: list[Annotated[list[str], Field(min_length=2, max_length=2)]] | Literal["srdf"] = Field(
        "srdf", description="geometry name pairs, or srdf: the model's pairs minus same/adjacent-joint ones"
    )


class ConstraintAxisAlignment(AxisAlignmentSpec, BoundRequired):
    pass


class ConstraintGazeAlignment(GazeAlignmentSpec, BoundRequired):
    """g = −aᵀu ≤ bound; bound = −cos θ keeps the target in a cone of half-angle θ."""


ConstraintSpec = Annotated[
    Union[
        ConstraintClearance,
        ConstraintSegmentClearance,
        ConstraintTargetDistance,
        ConstraintAxisAlignment,
        ConstraintGazeAlignment,
        ConstraintCollisionClearance,
        ConstraintSelfCollision,
    ],
    Field(discriminator="type"),
]


# ----------------------------------------------------------------------------- tuner
class LimitsSpec(Strict):
    position: bool = True
    velocity: bool = True
    acceleration: bool = True
    viability: bool = True


class TunerSpec(Strict):
    method: Literal["qp", "fixed", "bo", "learned", "pink", "mink", "hqp"] = Field(
        "qp",
        description="qp / fixed / bo / learned weights, or a peer: pink (Pink's IK with barriers), mink (mink's IK "
        "with collision avoidance limits), hqp (strict "
        "priorities, a lexicographic QP cascade)",
    )
    solver: str = "daqp"
    q_rule: Literal["adaptive", "fixed", "priority"] = Field(
        "adaptive",
        description="Q of the weight QP: adaptive 0.5|c| (the paper's prototype), fixed q_fixed·I, or priority "
        "(each task's weight pulled towards 1, less for later tasks; meant with columns: hierarchy)",
    )
    q_fixed: float = Field(1e-3, gt=0)
    priority_weight: float = Field(1.0, gt=0, description="priority rule: the first task's pull towards α = 1")
    priority_decay: float = Field(
        0.03, gt=0, le=1, description="priority rule: each later task's pull is this fraction of the one before"
    )
    columns: Literal["tasks", "hierarchy", "constrained"] = Field(
        "tasks",
        description="the weighted columns: each task's own command (the paper); hierarchy: what each task adds "
        "to the tasks before it, in their null space (softprio.hierarchy_columns); constrained: the same with the "
        "QP's rows kept at every level, a strict hierarchy's cascade (softprio.constrained_columns; reference tick)",
    )
    smoothing: float = Field(0.0, ge=0, description="R on α − α_prev: smoothing·I, or relative to |c| (smoothing_rule)")
    smoothing_rule: Literal["absolute", "relative"] = Field(
        "absolute", description="R = smoothing·I, or R_ii = smoothing·(0.5|c_i| + 1e-6) (dimensionless smoothing)"
    )
    slack_weight: float = Field(1e4, gt=0)
    fixed_weights: list[Annotated[float, Field(ge=0, le=1)]] | None = Field(
        None, description="for method fixed, each in [0, 1]; default all 1"
    )
    bo_evaluations: int = Field(20, ge=1, description="BO: evaluations per tuning step")
    bo_init_points: int = Field(5, ge=0, description="BO: random evaluations before the GP is used")
    bo_retune_rate: float = Field(10.0, gt=0, description="BO: tuning steps per second [Hz]")
    bo_horizon: float = Field(0.15, gt=0, description="BO: prediction horizon [s]")
    weights_file: str | None = Field(None, description="learned: a weights.json written by softprio learn")

    @model_validator(mode="after")
    def _learned_needs_file(self) -> TunerSpec:
        if self.method == "learned" and not self.weights_file:
            raise ValueError("method learned needs weights_file (softprio run ... --weights FILE)")
        if self.columns != "tasks" and self.method in ("pink", "mink", "hqp"):
            raise ValueError(f"columns {self.columns} weights the tasks' columns; peer {self.method} does not use them")
        return self


class SafetySpec(Strict):
    """Escape authority, sliding columns (softprio.safety) and stall recovery (softprio.recovery);
    off = the paper as printed."""

    escape: bool = Field(False, description="command U·alpha + delta (least norm) where the alpha-QP is infeasible")
    escape_metric: Literal["inertia", "identity"] = Field("inertia", description="norm of delta: M(q) or identity")
    slide: bool = Field(False, description="a sliding (tangent) column per objective task at active constraints")
    slide_activation: float = Field(
        0.02, gt=0, description="enforced margin below which a constraint is active [constraint units; m]"
    )
    slide_tasks: list[str] | None = Field(None, description="tasks with a sliding column; null = every goal task")
    slide_descent: bool = Field(
        True, description="with slide: one more column, the objectives' steepest descent within the tangent cone"
    )
    slide_circulation: float = Field(0.2, ge=0, lt=1, description="kappa: symmetric-case circulation threshold")
    circulation_direction: list[float] | None = Field(None, description="joint-space direction; null = first joint")
    recover: bool = Field(
        False, description="stall recovery: drive to a searched posture that meets the goals (softprio.recovery)"
    )
    recover_after: float = Field(0.5, ge=0, description="stalled time before a posture search [s]")
    recover_searches: int = Field(3, ge=1, description="most posture searches per episode")


class ConnectionSpec(Strict):
    """Where the commands go. ``simulation`` (default): softprio's own plant in its own loop,
    as fast as it computes. ``plant``: the same plant behind the real-time loop (wall-clock
    rate, deadlines, faults). ``franka`` / ``ur``: a robot at ``host`` driven from a host
    process (softprio.connection); obstacles and targets still come from the scenario's world."""

    type: Literal["simulation", "plant", "franka", "ur"] = "simulation"
    host: str | None = Field(None, description="robot address (franka, ur), e.g. 127.0.0.1 for franky-sim")
    realtime: Literal["auto", "enforce", "ignore"] = Field(
        "auto", description="franka: libfranka's real-time kernel check (auto: enforce on a PREEMPT_RT kernel)"
    )
    frequency: float = Field(500.0, gt=0, description="ur: RTDE frequency [Hz] (e-Series 500, CB3 125)")
    process: Literal["host", "inline"] = Field(
        "host", description="the robot's driver in a host process with a watchdog, or inside the control process"
    )
    watchdog: float = Field(0.01, gt=0, description="[s] without a command before the host process brakes")
    deadline: float = Field(1.0, gt=0, le=1, description="fraction of the period by which a command must be sent")
    max_misses: int = Field(10, ge=1, description="consecutive deadline misses that end the run in a safe stop")
    expiry_periods: float = Field(5.0, ge=1, description="periods a sent command stays valid at the robot")
    scene_hold_age: float = Field(
        0.05, gt=0, description="[s] an older scene inflates every obstacle clearance by max_obstacle_speed × age"
    )
    max_obstacle_speed: float = Field(0.25, ge=0, description="[m/s] the fastest any obstacle can move")
    max_scene_age: float = Field(0.2, gt=0, description="[s] an older scene measurement ends the run in a safe stop")
    move_to_start: bool = Field(False, description="move to start.q first (straight joint path, not checked)")
    start_tolerance: float = Field(0.05, gt=0, description="[rad] accepted gap between measured and start.q")
    velocity_state: Literal["commanded", "measured"] = Field(
        "commanded", description="acceleration level on a velocity robot: the joint speed the controller is given"
    )
    until_converged: float | None = Field(
        None, gt=0, description="[s] end the run once every objective has been converged this long (duration: the "
        "longest it may take); robot and plant connections only"
    )
    cpus: list[int] | None = Field(None, description="pin the loop to these CPUs")
    host_cpus: list[int] | None = Field(None, description="pin the host process to these CPUs")
    fifo_priority: int | None = Field(None, ge=1, le=99, description="SCHED_FIFO priority where permitted")

    @model_validator(mode="after")
    def _host(self) -> ConnectionSpec:
        if self.type in ("franka", "ur") and not self.host:
            raise ValueError(f"connection type {self.type} needs host (the robot's address)")
        if self.type == "simulation" and self.until_converged is not None:
            raise ValueError("until_converged needs a connection (plant, franka, ur): a simulation runs its whole "
                             "duration")  # fmt: skip
        return self


#: What each preset sets where a scenario leaves a field out (block, field) → value. ``paper``
#: is the method as printed (the schema's own defaults); ``improved`` adds softprio's relative
#: α smoothing, escape authority, sliding columns, stall recovery (in a scene with a posture
#: task, the one it redirects) and variable damping near singularities. Measured on arms no
#: built-in scene uses (a UR10 and an xArm7 reaching past a ball, tool point and every mesh
#: protected, nothing else set): the paper's defaults stalled
#: 483 and 389 mm short at the ball's boundary, the improved ones reached the goal (0.0 mm, +0.2
#: and +0.3 mm of clearance, 4.9 and 4.4 s; tests/test_presets.py).
PRESETS: dict[str, dict[tuple[str, str], object]] = {
    "paper": {},
    "improved": {
        ("tuner", "smoothing"): 10.0,
        ("tuner", "smoothing_rule"): "relative",
        ("safety", "escape"): True,
        ("safety", "slide"): True,
        ("safety", "recover"): True,
        ("control", "singular_damping"): 0.1,
    },
}


class Scenario(Strict):
    """A complete, runnable scene."""

    preset: Literal["paper", "improved"] = Field(
        "improved",
        description="defaults for the fields a scene leaves out: improved (softprio's) or paper (as printed)",
    )
    name: str = "custom"
    description: str = ""
    seed: int = Field(0, ge=0, description="seeds the random motions, the sensor's noise and the plant's noise")
    robot: RobotSpec = RobotSpec()
    control: ControlSpec = ControlSpec()
    plant: PlantSpec = PlantSpec()
    start: StartSpec
    world: WorldSpec = WorldSpec()
    sensor: SensorSpec = SensorSpec()
    tasks: list[TaskSpec] = Field(min_length=1)
    objectives: list[ObjectiveSpec] = []
    constraints: list[ConstraintSpec] = []
    limits: LimitsSpec = LimitsSpec()
    tuner: TunerSpec = TunerSpec()
    safety: SafetySpec = SafetySpec()
    connection: ConnectionSpec = ConnectionSpec()

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, raw: object) -> object:
        """Fill the fields the scene leaves out with its preset's values (explicit ones win)."""
        if not isinstance(raw, dict):
            return raw
        preset = raw.get("preset", "improved")
        if preset not in PRESETS:
            return raw  # the field's own validation names it
        raw = dict(raw)
        tasks = raw.get("tasks")
        posture = isinstance(tasks, list) and any(isinstance(t, dict) and t.get("type") == "posture" for t in tasks)
        for (block, key), value in PRESETS[preset].items():
            if (block, key) == ("safety", "recover") and not posture:
                continue  # the recovery redirects a posture task: without one it stays off
            section = raw.get(block, {})
            if isinstance(section, dict) and key not in section:
                raw[block] = {**section, key: value}
        return raw

    @model_validator(mode="after")
    def _level_matches_plant(self) -> Scenario:
        torque, mujoco = self.control.level == "torque", self.plant.type == "mujoco"
        if torque and not mujoco:
            raise ValueError("control.level torque needs plant.type mujoco (a kinematic plant takes motion commands)")
        if mujoco and not torque:
            raise ValueError("plant.type mujoco needs control.level torque (MuJoCo is driven by joint torques)")
        return self
