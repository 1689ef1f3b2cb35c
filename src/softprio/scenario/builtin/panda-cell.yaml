# A Panda cell (softprio's own scene, not the paper's; the Panda counterpart of ur5-cell): the arm
# stands on a table and reaches with its hand horizontal into a two-shelf rack for a goal between
# the shelves, while a cylinder the size of a person's forearm sweeps across the workspace at 8 cm/s.
#
# Every collision mesh of the arm, hand and fingers (convex hulls of the URDF meshes, coal
# distances) keeps 3 cm from each shelf's surface and 5 cm from the forearm's, the links above
# the base keep 2 cm from the table, and the model's self-collision pairs (its SRDF's, minus same-
# and adjacent-joint pairs) keep 1 cm. Rows farther than their activation margin (v/k + v dt for
# v = 1 m/s) are left out of the QP.
name: panda-cell
description: Panda on a table reaching between the shelves of a rack while a forearm-sized cylinder sweeps through
seed: 0
robot: {name: panda, acceleration_limit: 10.0, locked_joints: ["panda_finger_joint*"]}
control: {level: acceleration, dt: 0.01, duration: 10.0, singular_damping: 0.1}
start:
  q: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
world:
  targets:
    goal: {motion: {type: static, position: [0.45, -0.45, 0.30]}}
  obstacles:
    table: {shape: plane, radius: 0.0, motion: {type: static, position: [0.0, 0.0, 0.0]}}
    shelf_low: {shape: box, size: [0.40, 0.40, 0.02], motion: {type: static, position: [0.45, -0.55, 0.14]}}
    shelf_high: {shape: box, size: [0.40, 0.40, 0.02], motion: {type: static, position: [0.45, -0.55, 0.46]}}
    forearm: {shape: cylinder, radius: 0.04, length: 0.30, rpy: [0.0, 1.5707963, 0.0],
              motion: {type: linear, position: [0.30, 0.45, 0.55], velocity: [0.0, -0.08, 0.0]}}
sensor: {rate: null, noise_std: 0.0, latency: 0.0}
tasks:
  - {type: frame_position, name: hand_position, frame: panda_hand_tcp, target: goal, kp: 25.0, kd: 10.0}
  - {type: axis_alignment, name: hand_forward, frame: panda_hand_tcp, axis: z, direction: [0.0, -1.0, 0.0], kp: 25.0, kd: 10.0}
  - {type: axis_alignment, name: hand_level, frame: panda_hand_tcp, axis: y, direction: [1.0, 0.0, 0.0], kp: 25.0, kd: 10.0}
  - {type: posture, name: posture, q: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398], kp: 25.0, kd: 10.0}
  - {type: damping, name: damping, kd: 10.0}
objectives:
  - {type: target_distance, frame: panda_hand_tcp, target: goal, form: norm, weight: 1.0}
  - {type: axis_alignment, frame: panda_hand_tcp, axis: z, direction: [0.0, 1.0, 0.0], weight: 0.3}
constraints:
  - {type: collision_clearance, links: ["panda_link[2-7]*", "panda_hand*", "panda_*finger*"], obstacle: table, measure_from: surface, safety_distance: 0.02}
  - {type: collision_clearance, links: ["panda_link[1-7]*", "panda_hand*", "panda_*finger*"], obstacle: shelf_low, measure_from: surface, safety_distance: 0.03}
  - {type: collision_clearance, links: ["panda_link[1-7]*", "panda_hand*", "panda_*finger*"], obstacle: shelf_high, measure_from: surface, safety_distance: 0.03}
  - {type: collision_clearance, links: ["panda_link[1-7]*", "panda_hand*", "panda_*finger*"], obstacle: forearm, measure_from: surface, safety_distance: 0.05, separation_time: 1.0}
  - {type: self_collision, pairs: srdf, safety_distance: 0.01}
limits: {position: true, velocity: true, acceleration: true, viability: true}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
safety: {escape: true, slide: true, recover: false}
