# paper-static-improved with whole-arm clearance: besides the tool point, every collision
# geometry of the UR5 (the convex hull of each URDF collision mesh) must keep 0.1 m from the
# obstacle centre (collision_clearance, measure_from: centre; coal distances). With only tool0
# constrained the wrist passes 5-8 cm into the safety sphere; with hand-placed capsules between
# joint origins (paper-static-whole-arm-capsules, the cheaper approximation) the wrist_2 mesh,
# which sits off that line, still went up to 24 mm inside it.
#
# Conflict by construction (docs/guide/scenes.md, "Why the obstacle is not the authors'"): with example-robot-data frames the authors'
# obstacle (0.3, -0.25, 0.19) m lies 4.7 cm outside the fixed-weight path, so there would be
# nothing to tune. We start at the preferred posture q* (tool0 at (0.601, 0.011, 0.567) m)
# and put the obstacle at (0.575, -0.2, 0.425) m, on the straight way to p*: with fixed
# weights alpha = 1 the tool enters the 0.1 m safety sphere by several centimetres.
# Orientation: at q* the tool z axis points away from the goal direction, so the objective
# uses the tool x axis with n_d = (0, -1, 0): g_o2 = x^T n_d -> -1 when x = (0, 1, 0).
name: paper-static-whole-arm
description: paper-static-improved with clearance constraints on every collision mesh of the arm, not only the tool
seed: 0
robot: {name: ur5, acceleration_limit: 10.0}
control: {level: acceleration, dt: 0.01, duration: 8.0, singular_damping: 0.1}
start:
  q: [-2.8, -2.0, -1.15, 0.0, 0.0, 0.0]
  v: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
world:
  targets:
    goal: {motion: {type: static, position: [0.6, -0.5, 0.11]}}
  obstacles:
    ball: {radius: 0.05, motion: {type: static, position: [0.575, -0.2, 0.425]}}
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
  - {type: clearance, frame: tool0, obstacle: ball, safety_distance: 0.1, gain: 4.0}
  - {type: collision_clearance, links: all, obstacle: ball, measure_from: centre, safety_distance: 0.1, gain: 4.0}
limits: {position: true, velocity: true, acceleration: true, viability: true}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
# Relative alpha smoothing, escape authority and sliding columns (softprio.tuners.qp,
# softprio.safety); tuner.smoothing_rule=absolute with the earlier tuner.smoothing and
# safety.escape=false, safety.slide=false, control.singular_damping=0 give this scene's earlier
# settings without the safety layer (the campaigns' qp-improved-unguarded); singular_damping is the tasks' variable damping near singularities.
safety: {escape: true, slide: true, recover: true}
