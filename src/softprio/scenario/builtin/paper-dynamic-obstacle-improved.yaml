# paper-dynamic-obstacle with softprio's improvements, each a named setting: the camera
# estimator fits a line through the last 6 samples (smoothed velocity, position extrapolated
# to now), the controller keeps 35 mm more than the 0.1 m safety distance (reported against
# 0.1 m; 35 mm ≈ 0.2 m/s × the estimate's lag through a waypoint turn), the position objective
# is half-squared and alpha changes are penalised.
#
# An AGV-like obstacle roams the floor in front of the robot (a seeded random walk between
# waypoints drawn in a box, at 0.15 m/s); a camera sees it at 30 Hz with 2 mm noise and 30 ms
# latency. Task 3 is replaced by a repulsion of joint 4 (the wrist_1_joint origin) from the
# obstacle, and the constraint is that joint 4 keeps 0.1 m from it (eq. 22). Velocity level
# (eq. 23). The box covers where joint 4 ends near the goal (z ≈ 0), so the obstacle
# repeatedly drives through the arm's resting place.
name: paper-dynamic-obstacle-improved
description: paper-dynamic-obstacle with softprio's improvements (latency-compensating estimator, constraint inflation, half-squared objective, alpha smoothing)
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
sensor: {rate: 30.0, noise_std: 0.002, latency: 0.03, estimator: linear_fit, window: 6}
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
# Relative alpha smoothing, escape authority and sliding columns (softprio.tuners.qp,
# softprio.safety); tuner.smoothing_rule=absolute with the earlier tuner.smoothing and
# safety.escape=false, safety.slide=false, control.singular_damping=0 give this scene's earlier
# settings without the safety layer (the campaigns' qp-improved-unguarded); singular_damping is the tasks' variable damping near singularities.
safety: {escape: true, slide: true, recover: false}
