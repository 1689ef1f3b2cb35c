# paper-dynamic-target-improved, seen through a camera: the wandering target is marked by a
# 0.16 m ArUco marker (id 5, dictionary 4X4_50) standing upright, the target point 0.2 m to its
# right as printed (towards the robot) and level with its centre, so the tool reaching it does
# not hide it. The camera
# (640×480, 30 Hz, 30 ms to the controller) stands 1.6 m in front of the robot; MuJoCo renders each
# frame with the arm in it. The ball stays where the scenario puts it (static: known, as furniture
# is). A target not seen for 0.5 s stops the approach (the target frozen where the tool is).
name: paper-dynamic-target-camera
description: paper-dynamic-target-improved with the target found by its marker in rendered camera frames
seed: 0
robot: {name: ur5, acceleration_limit: 10.0}
control: {level: acceleration, dt: 0.01, duration: 15.0, singular_damping: 0.1}
start:
  q: [-2.8, -2.0, -1.15, 0.0, 0.0, 0.0]
  v: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
world:
  targets:
    goal: {motion: {type: random_walk, start: [0.6, -0.5, 0.11], low: [0.52, -0.58, 0.03], high: [0.68, -0.42, 0.19], speed: 0.05}}
  obstacles:
    ball: {radius: 0.05, motion: {type: static, position: [0.575, -0.2, 0.425]}}
sensor:
  rate: 30.0
  latency: 0.03
  estimator: linear_fit
  window: 6
  camera:
    intrinsics: {width: 640, height: 480, fovy: 58.0}
    mount: {position: [1.6, -0.4, 0.6], look_at: [0.6, -0.5, 0.1]}
    markers:
      - {id: 5, target: goal, size: 0.16, offset: [0.2, 0.0, 0.0], facing: [1.0, 0.1, 0.49], max_speed: 0.1}
    blind: {hold_age: 0.1, stop_age: 0.5, target_stop_age: 0.5}
tasks:
  - {type: frame_position, name: position, frame: tool0, target: goal, kp: 25.0, kd: 10.0}
  - {type: axis_alignment, name: orientation, frame: tool0, axis: x, direction: [0.0, 1.0, 0.0], kp: 25.0, kd: 10.0}
  - {type: posture, name: posture, q: [-2.8, -2.0, -1.15, 0.0, 0.0, 0.0], mask: [true, true, true, false, false, false], kp: 25.0, kd: 10.0}
  - {type: damping, name: damping, kd: 10.0}
objectives:
  - {type: target_distance, frame: tool0, target: goal, form: half_squared, weight: 1.0}
  - {type: axis_alignment, frame: tool0, axis: x, direction: [0.0, -1.0, 0.0], weight: 0.39}
constraints:
  - {type: clearance, frame: tool0, obstacle: ball, safety_distance: 0.1, gain: 4.0, inflation: 0.005}
limits: {position: true, velocity: true, acceleration: true, viability: true}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
safety: {escape: true, slide: true, recover: false}
