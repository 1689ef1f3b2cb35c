name: panda-moving-obstacle
description: panda-static with the obstacle circling across the reach at 0.6 rad/s
seed: 0
robot:
  name: panda
  urdf: null
  mesh_dir: null
  acceleration_limit: 10.0
  locked_joints:
  - panda_finger_joint*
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
  - -0.785398
  - 0.0
  - -2.35619
  - 0.0
  - 1.5707
  - 0.785398
  v: null
world:
  targets:
    goal:
      motion:
        type: static
        position:
        - 0.35
        - 0.45
        - 0.25
  obstacles:
    ball:
      motion:
        type: circular
        center:
        - 0.4
        - 0.22
        - 0.4
        radius: 0.08
        rate: 0.6
        normal:
        - 1.0
        - 0.0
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
sensor:
  rate: null
  noise_std: 0.0
  latency: 0.0
  estimator: last
  window: 6
tasks:
- name: hand_position
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: frame_position
  frame: panda_hand_tcp
  target: goal
- name: hand_down
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: axis_alignment
  frame: panda_hand_tcp
  axis: z
  direction:
  - 0.0
  - 0.0
  - -1.0
- name: hand_yaw
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: axis_alignment
  frame: panda_hand_tcp
  axis: x
  direction:
  - 1.0
  - 0.0
  - 0.0
- name: posture
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: posture
  q:
  - 0.0
  - -0.785398
  - 0.0
  - -2.35619
  - 0.0
  - 1.5707
  - 0.785398
  mask: null
- name: shoulder
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: posture
  q:
  - 0.0
  - -0.785398
  - 0.0
  - -2.35619
  - 0.0
  - 1.5707
  - 0.785398
  mask:
  - true
  - true
  - false
  - false
  - false
  - false
  - false
- name: hand_away
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: repulsion
  frame: panda_hand_tcp
  obstacle: ball
  distance: 0.2
- name: wrist_away
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: repulsion
  frame: panda_joint6
  obstacle: ball
  distance: 0.2
- type: damping
  name: damping
  kd: 10.0
objectives:
- weight: 1.0
  tolerance: 0.0
  type: target_distance
  frame: panda_hand_tcp
  target: goal
  form: norm
- weight: 0.3
  tolerance: 0.0
  type: axis_alignment
  frame: panda_hand_tcp
  axis: z
  direction:
  - 0.0
  - 0.0
  - 1.0
constraints:
- kind: inequality
  gain: 4.0
  bound: -0.1
  inflation: 0.0
  type: clearance
  frame: panda_hand_tcp
  obstacle: ball
  safety_distance: 0.1
- kind: inequality
  gain: 4.0
  bound: -0.1
  inflation: 0.0
  safety_distance: 0.1
  activation: null
  type: collision_clearance
  links: all
  obstacle: ball
  measure_from: centre
  separation_time: 0.0
limits:
  position: true
  velocity: true
  acceleration: true
  viability: true
tuner:
  method: fixed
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
