# fr3-static with the ball rising at 8 cm/s through the hand's path from below: it crosses the
# straight line to the goal while the hand is on its way there (about 1-2 s in), then leaves
# upwards, clear of the arm at the goal, so the goal is reachable at the end and the avoidance
# happens in motion. Franka FR3 as franky-sim simulates it, from franky-sim's start posture,
# with the Panda scene's 8 tasks; clearance for the hand point and every collision mesh.
name: fr3-moving-obstacle
description: fr3-static with the ball rising through the reach at 0.08 m/s
seed: 0
# 10 rad/s²: the FR3's joint acceleration limit (its datasheet's, on every joint).
robot: {name: fr3, acceleration_limit: 10.0}
# 500 Hz: the rate of the real-time loop that sends these commands to franky-sim or a robot.
control: {level: acceleration, dt: 0.002, duration: 6.0, singular_damping: 0.1}
start:
  q: [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]
world:
  targets:
    goal: {motion: {type: static, position: [0.45, 0.30, 0.30]}}
  obstacles:
    ball: {radius: 0.05, motion: {type: linear, position: [0.52, 0.12, 0.25], velocity: [0.0, 0.0, 0.08]}}
tasks:
  - {type: frame_position, name: hand_position, frame: fr3_hand_tcp, target: goal}
  - {type: axis_alignment, name: hand_down, frame: fr3_hand_tcp, axis: z, direction: [0.0, 0.0, -1.0]}
  - {type: axis_alignment, name: hand_yaw, frame: fr3_hand_tcp, axis: x, direction: [1.0, 0.0, 0.0]}
  # The start posture as the reference: it is where franky-sim holds the arm, far from every limit.
  - {type: posture, name: posture, q: [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]}
  - {type: posture, name: shoulder, q: [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785], mask: [true, true, false, false, false, false, false]}
  - {type: repulsion, name: hand_away, frame: fr3_hand_tcp, obstacle: ball, distance: 0.2}
  - {type: repulsion, name: wrist_away, frame: fr3_joint6, obstacle: ball, distance: 0.2}
  - {type: damping, name: damping, kd: 10.0}
objectives:
  # norm with a 3 mm tolerance, as in panda-static (see its comments): with ½e² or the full norm's
  # pull up to the goal the hand stopped short or kept tilting at a boundary.
  - {type: target_distance, frame: fr3_hand_tcp, target: goal, form: norm, weight: 1.0, tolerance: 0.003}
  - {type: axis_alignment, frame: fr3_hand_tcp, axis: z, direction: [0.0, 0.0, 1.0], weight: 0.3}
constraints:
  - {type: clearance, frame: fr3_hand_tcp, obstacle: ball, safety_distance: 0.1}
  # Every collision mesh (convex hulls of the *_coll.stl meshes and the fingers' boxes) 0.1 m from
  # the ball's centre: the ball passes the hand's side, which the tool point alone does not cover.
  - {type: collision_clearance, links: all, obstacle: ball, measure_from: centre, safety_distance: 0.1}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
# panda-moving-obstacle's improved settings (relative alpha smoothing, escape authority, sliding
# columns; singular_damping above). No stall recovery: its witness posture is searched for the
# ball where it is measured then, and is stale once the ball moves on.
safety: {escape: true, slide: true, recover: false}
