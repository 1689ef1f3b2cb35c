# The paper's randomly dynamic obstacle (Sec. III-D-1), paper-faithful settings.
#
# An AGV-like obstacle roams the floor in front of the robot (a seeded random walk between
# waypoints drawn in a box, at 0.15 m/s); a camera sees it at 30 Hz with 2 mm noise and 30 ms
# latency. Task 3 is replaced by a repulsion of joint 4 (the wrist_1_joint origin) from the
# obstacle, and the constraint is that joint 4 keeps 0.1 m from it (eq. 22). Velocity level
# (eq. 23). The box covers where joint 4 ends near the goal (z ≈ 0), so the obstacle
# repeatedly drives through the arm's resting place.
preset: paper  # the method as printed: every field left out takes the paper's value
name: paper-dynamic-obstacle
description: UR5 reaches p* while joint 4 avoids an AGV moving at random, seen by a 30 Hz camera (paper Sec. III-D-1)
seed: 0
robot: {name: ur5, acceleration_limit: 10.0}
control: {level: velocity, dt: 0.01, duration: 20.0}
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
sensor: {rate: 30.0, noise_std: 0.002, latency: 0.03}
tasks:
  - {type: frame_position, name: position, frame: tool0, target: goal, kp: 2.0}
  - {type: axis_alignment, name: orientation, frame: tool0, axis: x, direction: [0.0, 1.0, 0.0], kp: 2.0}
  - {type: repulsion, name: joint4_repulsion, frame: wrist_1_joint, obstacle: agv, distance: 0.15, kp: 2.0}
objectives:
  - {type: target_distance, frame: tool0, target: goal, form: norm, weight: 1.0}
  - {type: axis_alignment, frame: tool0, axis: x, direction: [0.0, -1.0, 0.0], weight: 0.39}
constraints:
  - {type: clearance, frame: wrist_1_joint, obstacle: agv, safety_distance: 0.1, gain: 4.0}
limits: {position: true, velocity: true, acceleration: true, viability: true}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 0.0}
