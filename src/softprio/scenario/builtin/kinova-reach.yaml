# Kinova Jaco 2 (j2s6s200, 6 DoF) whose base, forearm and wrist joints are continuous (no
# position limit; Pinocchio stores each as (cos θ, sin θ), so nq = 9, nv = 6). Joint positions in
# this file (start.q, posture q) are angles [rad]; a continuous joint's posture error is taken the
# short way round (pin.difference). The hand reaches a goal on the far side of the base joint's
# ±π seam (its angle goes from 3.0 rad to about -2.7 rad, i.e. +0.58 rad through π) past a ball
# near the straight hand path; every collision mesh of the arm keeps 0.1 m from the ball's centre.
name: kinova-reach
description: Kinova Jaco (6 DoF, three continuous joints) reaching across the base joint's ±π seam past a ball
seed: 0
robot: {name: kinova, acceleration_limit: 5.0}
control: {level: acceleration, dt: 0.01, duration: 10.0, singular_damping: 0.1}
start:
  q: [3.0, 3.3, 1.2, 0.0, 2.2, 0.0]
world:
  targets:
    goal: {motion: {type: static, position: [0.114, 0.426, 0.665]}}
  obstacles:
    ball: {radius: 0.04, motion: {type: static, position: [0.03, 0.53, 0.74]}}
tasks:
  - {type: frame_position, name: hand_position, frame: j2s6s200_end_effector, target: goal}
  - {type: posture, name: posture, q: [3.0, 3.3, 1.2, 0.0, 2.2, 0.0]}
  - {type: repulsion, name: hand_away, frame: j2s6s200_end_effector, obstacle: ball, distance: 0.2}
  - {type: damping, name: damping, kd: 10.0}
objectives:
  - {type: target_distance, frame: j2s6s200_end_effector, target: goal, form: norm, weight: 1.0}
constraints:
  - {type: collision_clearance, links: all, obstacle: ball, measure_from: centre, safety_distance: 0.1}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
safety: {escape: true, slide: true, recover: false}
