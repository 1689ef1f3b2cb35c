name: talos-moving-obstacle
description: talos-static with the left obstacle circling and the right one drifting
  toward the body; the left goal (and the gaze) moves
seed: 0
robot:
  name: talos
  urdf: null
  mesh_dir: null
  acceleration_limit: 10.0
  locked_joints:
  - root_joint
  - leg_*
  joint_damping: null
control:
  level: acceleration
  dt: 0.01
  duration: 10.0
  implementation: auto
  singular_damping: 0.1
  singular_threshold: 0.15
plant:
  type: kinematic
  timestep: 0.001
  q_noise_std: 0.0
  v_noise_std: 0.0
start:
  q:
  - 0.0
  - 0.0068
  - 0.2585
  - 0.173
  - -0.0002
  - -0.5254
  - 0.0
  - 0.0
  - 0.1
  - 0.0
  - -0.2585
  - -0.173
  - 0.0002
  - -0.5254
  - 0.0
  - 0.0
  - 0.1
  - 0.0
  - 0.0
  - 0.0
  v: null
world:
  targets:
    left_goal:
      motion:
        type: linear
        position:
        - 0.45
        - 0.3
        - 1.0
        velocity:
        - 0.0
        - -0.01
        - 0.0
    right_goal:
      motion:
        type: static
        position:
        - 0.45
        - -0.2
        - 0.85
  obstacles:
    ball_left:
      motion:
        type: circular
        center:
        - 0.207
        - 0.274
        - 0.755
        radius: 0.06
        rate: 0.8
        normal:
        - 0.0
        - 1.0
        - 0.0
        phase: 0.0
      shape: sphere
      radius: 0.05
      size: null
      length: null
      rpy:
      - 0.0
      - 0.0
      - 0.0
    ball_right:
      motion:
        type: linear
        position:
        - 0.36
        - -0.33
        - 0.66
        velocity:
        - -0.03
        - 0.0
        - 0.0
      shape: sphere
      radius: 0.05
      size: null
      length: null
      rpy:
      - 0.0
      - 0.0
      - 0.0
sensor:
  rate: null
  noise_std: 0.0
  latency: 0.0
  estimator: last
  window: 6
tasks:
- name: left_hand
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: frame_position
  frame: gripper_left_base_link
  target: left_goal
- name: right_hand
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: frame_position
  frame: gripper_right_base_link
  target: right_goal
- name: left_hand_orientation
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: orientation
  frame: gripper_left_base_link
  rpy:
  - 0.479
  - -0.127
  - -1.228
- name: right_hand_orientation
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: orientation
  frame: gripper_right_base_link
  rpy:
  - 0.246
  - 0.129
  - -2.001
- name: gaze
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: gaze
  frame: rgbd_optical_frame
  axis: z
  target: left_goal
- name: torso_upright
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: posture
  q:
  - 0.0
  - 0.0068
  - 0.2585
  - 0.173
  - -0.0002
  - -0.5254
  - 0.0
  - 0.0
  - 0.1
  - 0.0
  - -0.2585
  - -0.173
  - 0.0002
  - -0.5254
  - 0.0
  - 0.0
  - 0.1
  - 0.0
  - 0.0
  - 0.0
  mask:
  - true
  - true
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
  - false
- name: posture
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: posture
  q:
  - 0.0
  - 0.0068
  - 0.2585
  - 0.173
  - -0.0002
  - -0.5254
  - 0.0
  - 0.0
  - 0.1
  - 0.0
  - -0.2585
  - -0.173
  - 0.0002
  - -0.5254
  - 0.0
  - 0.0
  - 0.1
  - 0.0
  - 0.0
  - 0.0
  mask: null
- name: left_hand_away
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: repulsion
  frame: gripper_left_base_link
  obstacle: ball_left
  distance: 0.2
- name: right_hand_away
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: repulsion
  frame: gripper_right_base_link
  obstacle: ball_right
  distance: 0.2
- type: damping
  name: damping
  kd: 10.0
objectives:
- weight: 1.0
  tolerance: 0.0
  type: target_distance
  frame: gripper_left_base_link
  target: left_goal
  form: half_squared
- weight: 1.0
  tolerance: 0.0
  type: target_distance
  frame: gripper_right_base_link
  target: right_goal
  form: half_squared
- weight: 0.05
  tolerance: 0.0
  type: gaze_alignment
  frame: rgbd_optical_frame
  axis: z
  target: left_goal
constraints:
- kind: inequality
  gain: 4.0
  bound: -0.1
  inflation: 0.0
  type: clearance
  frame: gripper_left_base_link
  obstacle: ball_left
  safety_distance: 0.1
- kind: inequality
  gain: 4.0
  bound: -0.1
  inflation: 0.0
  type: clearance
  frame: gripper_right_base_link
  obstacle: ball_right
  safety_distance: 0.1
- kind: inequality
  gain: 4.0
  bound: -0.1
  inflation: 0.0
  safety_distance: 0.1
  activation: null
  type: collision_clearance
  links:
  - arm_left_*
  - gripper_left_*
  - torso_*
  obstacle: ball_left
  measure_from: centre
  separation_time: 0.0
- kind: inequality
  gain: 4.0
  bound: -0.1
  inflation: 0.0
  safety_distance: 0.1
  activation: null
  type: collision_clearance
  links:
  - arm_right_*
  - gripper_right_*
  - torso_*
  obstacle: ball_right
  measure_from: centre
  separation_time: 0.0
limits:
  position: true
  velocity: true
  acceleration: true
  viability: true
tuner:
  method: qp
  solver: daqp
  q_rule: adaptive
  q_fixed: 0.001
  smoothing: 10.0
  smoothing_rule: relative
  slack_weight: 10000.0
  fixed_weights: null
  bo_evaluations: 20
  bo_init_points: 5
  bo_retune_rate: 10.0
  bo_horizon: 0.15
  weights_file: null
safety:
  escape: true
  escape_metric: inertia
  slide: true
  slide_activation: 0.02
  slide_tasks: null
  slide_descent: true
  slide_circulation: 0.2
  circulation_direction: null
  recover: false
  recover_after: 0.5
  recover_searches: 3
