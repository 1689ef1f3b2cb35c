# Talos upper body (fixed base: the floating root and both legs locked at the SRDF posture;
# torso 2 + arms 2x7 + grippers 2 + head 2 = 20 DoF) with 10 tasks: both hands' positions and full
# orientations (log3; a grasp orientation for each goal), a gaze at the left goal, torso and whole-body postures, two
# repulsions and joint damping. Each hand reaches a goal past an obstacle placed under its
# fixed-weight path (the conflict is made by construction, as in the UR5 scenes; see docs/guide/scenes.md, "Why the obstacle is not the authors'"): with fixed weights
# alpha = 1 the postures hold the hands low, where the gripper meshes enter the 0.1 m safety
# spheres. Clearance is kept for both hand points and every arm and gripper collision mesh; the
# balls sit 4 cm further out than with the earlier capsules, whose start pose had the gripper
# motor meshes 3 cm inside.
name: talos-static
description: Talos upper body (20 DoF, 10 tasks) reaching with both hands past two static obstacles, gaze on the left goal
seed: 0
robot: {name: talos, acceleration_limit: 10.0, locked_joints: [root_joint, "leg_*"]}
control: {level: acceleration, dt: 0.01, duration: 10.0, singular_damping: 0.1}
start:
  q: [0.0, 0.0068, 0.2585, 0.173, -0.0002, -0.5254, 0.0, 0.0, 0.1, 0.0, -0.2585, -0.173, 0.0002, -0.5254, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0]
world:
  targets:
    left_goal: {motion: {type: static, position: [0.45, 0.25, 1.0]}}
    right_goal: {motion: {type: static, position: [0.45, -0.2, 0.85]}}
  obstacles:
    ball_left: {radius: 0.05, motion: {type: static, position: [0.207, 0.274, 0.725]}}
    ball_right: {radius: 0.05, motion: {type: static, position: [0.243, -0.30, 0.695]}}
tasks:
  - {type: frame_position, name: left_hand, frame: gripper_left_base_link, target: left_goal}
  - {type: frame_position, name: right_hand, frame: gripper_right_base_link, target: right_goal}
  - {type: orientation, name: left_hand_orientation, frame: gripper_left_base_link, rpy: [0.479, -0.127, -1.228]}
  - {type: orientation, name: right_hand_orientation, frame: gripper_right_base_link, rpy: [0.246, 0.129, -2.001]}
  - {type: gaze, name: gaze, frame: rgbd_optical_frame, axis: z, target: left_goal}
  - {type: posture, name: torso_upright, q: [0.0, 0.0068, 0.2585, 0.173, -0.0002, -0.5254, 0.0, 0.0, 0.1, 0.0, -0.2585, -0.173, 0.0002, -0.5254, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0], mask: [true, true, false, false, false, false, false, false, false, false, false, false, false, false, false, false, false, false, false, false]}
  - {type: posture, name: posture, q: [0.0, 0.0068, 0.2585, 0.173, -0.0002, -0.5254, 0.0, 0.0, 0.1, 0.0, -0.2585, -0.173, 0.0002, -0.5254, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0]}
  - {type: repulsion, name: left_hand_away, frame: gripper_left_base_link, obstacle: ball_left, distance: 0.2}
  - {type: repulsion, name: right_hand_away, frame: gripper_right_base_link, obstacle: ball_right, distance: 0.2}
  - {type: damping, name: damping, kd: 10.0}
objectives:
  - {type: target_distance, frame: gripper_left_base_link, target: left_goal, form: half_squared, weight: 1.0}
  - {type: target_distance, frame: gripper_right_base_link, target: right_goal, form: half_squared, weight: 1.0}
  - {type: gaze_alignment, frame: rgbd_optical_frame, axis: z, target: left_goal, weight: 0.05}
constraints:
  - {type: clearance, frame: gripper_left_base_link, obstacle: ball_left, safety_distance: 0.1}
  - {type: clearance, frame: gripper_right_base_link, obstacle: ball_right, safety_distance: 0.1}
  # Every collision mesh of each arm and gripper and of the torso (convex hulls, coal) 0.1 m from the ball on its side.
  - {type: collision_clearance, links: ["arm_left_*", "gripper_left_*", "torso_*"], obstacle: ball_left, measure_from: centre, safety_distance: 0.1}
  - {type: collision_clearance, links: ["arm_right_*", "gripper_right_*", "torso_*"], obstacle: ball_right, measure_from: centre, safety_distance: 0.1}
tuner: {method: qp, solver: daqp, q_rule: adaptive, smoothing: 10.0, smoothing_rule: relative}
# Relative alpha smoothing, escape authority and sliding columns (softprio.tuners.qp,
# softprio.safety); tuner.smoothing_rule=absolute with the earlier tuner.smoothing and
# safety.escape=false, safety.slide=false, control.singular_damping=0 give this scene's earlier
# settings without the safety layer (the campaigns' qp-improved-unguarded); singular_damping is the tasks' variable damping near singularities.
safety: {escape: true, slide: true, recover: false}
