# ur5-cell on MuJoCo rigid-body physics at torque level (as ur5-static-torque: tau = M q̈* + h,
# effort limits as QP rows, 500 Hz control, 2 kHz simulation, 0.5 N·m·s/rad joint damping): the
# shelves, the table and the sweeping cylinder are mocap geoms of the same shapes, so a violation
# is a real contact, and MuJoCo measures every collision row on its own hulls of the meshes.
#
# A UR5 cell (softprio's own scene, not the paper's): the arm stands on a table and reaches into
# a two-shelf rack for a goal between the shelves, while a cylinder the size of a person's
# forearm sweeps across the workspace in front of the rack at 8 cm/s.
#
# Every movable collision mesh of the UR5 (convex hulls of its URDF meshes, coal distances) keeps
# 3 cm from each shelf's surface and 5 cm from the forearm's, the links above the shoulder keep
# 2 cm from the table, and the link pairs of the model's self-collision list (minus same- and
# adjacent-joint pairs) keep 1 cm from each other. Rows farther than their activation margin
# (v/k + v dt for v = 1 m/s) are left out of the QP.
name: ur5-cell-torque
description: ur5-cell on MuJoCo physics at torque level (mocap shelves, table and cylinder; effort limits as QP rows)
seed: 0
robot: {name: ur5, acceleration_limit: 10.0, joint_damping: 0.5}
control: {level: torque, dt: 0.002, duration: 10.0, singular_damping: 0.1}
plant: {type: mujoco, timestep: 0.0005, q_noise_std: 0.0, v_noise_std: 0.0}
start:
  q: [-2.8, -2.0, -1.15, 0.0, 0.0, 0.0]
  v: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
world:
  targets:
    goal: {motion: {type: static, position: [0.55, -0.40, 0.25]}}
  obstacles:
    table: {shape: plane, radius: 0.0, motion: {type: static, position: [0.0, 0.0, 0.0]}}
    shelf_low: {shape: box, size: [0.30, 0.40, 0.02], motion: {type: static, position: [0.55, -0.50, 0.09]}}
    shelf_high: {shape: box, size: [0.30, 0.40, 0.02], motion: {type: static, position: [0.55, -0.50, 0.41]}}
    forearm: {shape: cylinder, radius: 0.04, length: 0.30, rpy: [0.0, 1.5707963, 0.0],
              motion: {type: linear, position: [0.35, 0.45, 0.40], velocity: [0.0, -0.08, 0.0]}}
sensor: {rate: null, noise_std: 0.0, latency: 0.0}
tasks:
  - {type: frame_position, name: position, frame: tool0, target: goal, kp: 25.0, kd: 10.0}
  - {type: axis_alignment, name: orientation, frame: tool0, axis: x, direction: [0.0, 1.0, 0.0], kp: 25.0, kd: 10.0}
  - {type: posture, name: posture, q: [-2.8, -2.0, -1.15, 0.0, 0.0, 0.0], mask: [true, true, true, false, false, false], kp: 25.0, kd: 10.0}
  - {type: damping, name: damping, kd: 10.0}
objectives:
  - {type: target_distance, frame: tool0, target: goal, form: half_squared, weight: 1.0}
  - {type: axis_alignment, frame: tool0, axis: x, direction: [0.0, -1.0, 0.0], weight: 0.39}
constraints:
  - {type: collision_clearance, links: ["upper_arm*", "forearm*", "wrist_*", "ee_*"], obstacle: table, measure_from: surface, safety_distance: 0.02}
  - {type: collision_clearance, links: ["shoulder*", "upper_arm*", "forearm*", "wrist_*", "ee_*"], obstacle: shelf_low, measure_from: surface, safety_distance: 0.03}
  - {type: collision_clearance, links: ["shoulder*", "upper_arm*", "forearm*", "wrist_*", "ee_*"], obstacle: shelf_high, measure_from: surface, safety_distance: 0.03}
  - {type: collision_clearance, links: ["shoulder*", "upper_arm*", "forearm*", "wrist_*", "ee_*"], obstacle: forearm, measure_from: surface, safety_distance: 0.05, separation_time: 1.0}
  - {type: self_collision, pairs: srdf, safety_distance: 0.01}
limits: {position: true, velocity: true, acceleration: true, viability: true}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
safety: {escape: true, slide: true, recover: false}
