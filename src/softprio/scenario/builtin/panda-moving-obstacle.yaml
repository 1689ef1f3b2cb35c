# As panda-static with the obstacle on a circle of 8 cm radius about the static position. Franka Panda (7 DoF; the two finger joints locked) with 8 tasks: hand position, two hand
# axes (pointing down, fixed yaw), whole-arm and shoulder postures, two repulsions and joint
# damping. The hand reaches sideways and down past a static obstacle placed on the way
# (the conflict is made by construction, as in the UR5 scenes; see docs/guide/scenes.md, "Why the obstacle is not the authors'"): with fixed weights alpha = 1 the
# postures stall the hand 0.35 m short, where its capsule is 5 cm inside the safety sphere.
# Clearance is kept for the hand point and every collision mesh of the robot.
name: panda-moving-obstacle
description: panda-static with the obstacle circling across the reach at 0.6 rad/s
seed: 0
robot: {name: panda, acceleration_limit: 10.0, locked_joints: ["panda_finger_joint*"]}
control: {level: acceleration, dt: 0.01, duration: 10.0, singular_damping: 0.1}
start:
  q: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]
world:
  targets:
    goal: {motion: {type: static, position: [0.35, 0.45, 0.25]}}
  obstacles:
    ball: {radius: 0.05, motion: {type: circular, center: [0.40, 0.22, 0.40], radius: 0.08, rate: 0.6, normal: [1.0, 0.0, 0.0]}}
tasks:
  - {type: frame_position, name: hand_position, frame: panda_hand_tcp, target: goal}
  - {type: axis_alignment, name: hand_down, frame: panda_hand_tcp, axis: z, direction: [0.0, 0.0, -1.0]}
  - {type: axis_alignment, name: hand_yaw, frame: panda_hand_tcp, axis: x, direction: [1.0, 0.0, 0.0]}
  - {type: posture, name: posture, q: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]}
  - {type: posture, name: shoulder, q: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398], mask: [true, true, false, false, false, false, false]}
  - {type: repulsion, name: hand_away, frame: panda_hand_tcp, obstacle: ball, distance: 0.2}
  - {type: repulsion, name: wrist_away, frame: panda_joint6, obstacle: ball, distance: 0.2}
  - {type: damping, name: damping, kd: 10.0}
objectives:
  # norm, not half_squared: with ½e² the pull fades as e², so at a boundary 6 cm of position
  # error cost less (½·0.06² = 0.0018) than the tilt that removes it (0.3 · 0.02 = 0.006) and the
  # weighted optimum stopped short (53 % of panda-placements reached; 81 % with the norm).
  - {type: target_distance, frame: panda_hand_tcp, target: goal, form: norm, weight: 1.0}
  - {type: axis_alignment, frame: panda_hand_tcp, axis: z, direction: [0.0, 0.0, 1.0], weight: 0.3}
constraints:
  - {type: clearance, frame: panda_hand_tcp, obstacle: ball, safety_distance: 0.1}
  # Every collision mesh of the arm, hand and fingers (convex hulls, coal) 0.1 m from the ball's
  # centre; the earlier forearm/hand capsules let the hand mesh 40 mm inside it.
  - {type: collision_clearance, links: all, obstacle: ball, measure_from: centre, safety_distance: 0.1}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
# Relative alpha smoothing, escape authority and sliding columns (softprio.tuners.qp,
# softprio.safety); tuner.smoothing_rule=absolute with the earlier tuner.smoothing and
# safety.escape=false, safety.slide=false, control.singular_damping=0 give this scene's earlier
# settings without the safety layer (the campaigns' qp-improved-unguarded); singular_damping is the tasks' variable damping near singularities.
safety: {escape: true, slide: true, recover: false}
