# paper-dynamic-obstacle-improved, seen through a camera as in the paper's experiment: the AGV
# carries a 0.16 m ArUco marker (id 3, dictionary 4X4_50) on an upright plate turned towards the
# camera, which stands in the cell in front of the robot and to its side, 0.35 m above the floor
# (640×480, 30 Hz); MuJoCo renders each frame (the arm drawn from its
# collision meshes, so it hides the marker when it passes in front of it), OpenCV finds the marker
# and its pose, and the measurement reaches the controller 30 ms after the exposure. The same
# line-fit estimator runs on the sightings. While the marker is hidden the AGV's last estimate is
# held and the wrist's clearance grows by 0.25 m/s × the sighting's age (after 0.1 s); after
# 0.5 s unseen the arm holds (the goal frozen where the tool is, the grown clearance in force).
name: paper-dynamic-obstacle-camera
description: paper-dynamic-obstacle-improved with the AGV found by its marker in rendered camera frames (occlusion by the arm, clearance grown while unseen)
seed: 0
robot: {name: ur5, acceleration_limit: 10.0}
control: {level: velocity, dt: 0.01, duration: 20.0, singular_damping: 0.1}
start:
  q: [-2.8, -2.0, -1.15, 0.0, 0.0, 0.0]
  v: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
world:
  targets:
    goal: {motion: {type: static, position: [0.6, -0.5, 0.11]}}
  obstacles:
    agv:
      radius: 0.05
      motion: {type: random_walk, start: [0.85, -0.3, 0.02], low: [0.45, -0.6, 0.0], high: [0.85, -0.15, 0.05], speed: 0.15}
sensor:
  rate: 30.0
  latency: 0.03
  estimator: linear_fit
  window: 6
  camera:
    intrinsics: {width: 640, height: 480, fovy: 58.0}
    mount: {position: [1.2, -1.4, 0.35], look_at: [0.65, -0.4, 0.0]}
    markers:
      - {id: 3, obstacle: agv, size: 0.16, offset: [0.0, 0.0, -0.06], facing: [0.35, -1.1, 0.33], max_speed: 0.25}
    blind: {hold_age: 0.1, stop_age: 0.5, hold: retreat}
tasks:
  - {type: frame_position, name: position, frame: tool0, target: goal, kp: 2.0}
  - {type: axis_alignment, name: orientation, frame: tool0, axis: x, direction: [0.0, 1.0, 0.0], kp: 2.0}
  - {type: repulsion, name: joint4_repulsion, frame: wrist_1_joint, obstacle: agv, distance: 0.15, kp: 2.0}
objectives:
  - {type: target_distance, frame: tool0, target: goal, form: half_squared, weight: 1.0}
  - {type: axis_alignment, frame: tool0, axis: x, direction: [0.0, -1.0, 0.0], weight: 0.39}
constraints:
  - {type: clearance, frame: wrist_1_joint, obstacle: agv, safety_distance: 0.1, gain: 4.0, inflation: 0.035}
limits: {position: true, velocity: true, acceleration: true, viability: true}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
safety: {escape: true, slide: true, recover: false}
