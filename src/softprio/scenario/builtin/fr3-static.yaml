# Franka FR3 as franky-sim simulates it (robot fr3: franky-sim's URDF and collision meshes, the
# fingers locked at franky-sim's opening) with the Panda scene's 8 tasks: hand position, two
# hand axes (down, fixed yaw), whole-arm and shoulder postures, two repulsions, joint damping.
# The start is franky-sim's start posture, where franky-sim always puts the arm, so the same
# scene runs there without a move to the start first. The ball sits on the straight line from
# the hand to the goal (the conflict is made by construction, as in the Panda and UR5 scenes):
# with fixed weights alpha = 1 the postures stall the hand 0.29 m short with the fingers inside
# the safety sphere. Clearance is kept for the hand point and every collision mesh.
name: fr3-static
description: FR3 (7 DoF, 8 tasks) from franky-sim's start posture reaching past a static ball, whole-arm clearance, 500 Hz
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
    ball: {radius: 0.05, motion: {type: static, position: [0.50, 0.15, 0.42]}}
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
  # the ball's centre: at the goal it is link7's mesh, not the tool point, that rests on the boundary.
  - {type: collision_clearance, links: all, obstacle: ball, measure_from: centre, safety_distance: 0.1}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
# panda-static's improved settings (relative alpha smoothing, escape authority, sliding columns,
# stall recovery; singular_damping above): the scene is meant to run as the Panda's does.
safety: {escape: true, slide: true, recover: true}
