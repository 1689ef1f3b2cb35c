name: paper-static-whole-arm
description: paper-static-improved with clearance constraints on every collision mesh
  of the arm, not only the tool
seed: 0
robot:
  name: ur5
  urdf: null
  mesh_dir: null
  acceleration_limit: 10.0
  locked_joints: []
  joint_damping: null
control:
  level: acceleration
  dt: 0.01
  duration: 8.0
  implementation: auto
  singular_damping: 0.0
  singular_threshold: 0.15
plant:
  type: kinematic
  timestep: 0.001
  q_noise_std: 0.0
  v_noise_std: 0.0
start:
  q:
  - -2.8
  - -2.0
  - -1.15
  - 0.0
  - 0.0
  - 0.0
  v:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
world:
  targets:
    goal:
      motion:
        type: static
        position:
        - 0.6
        - -0.5
        - 0.11
  obstacles:
    ball:
      motion:
        type: static
        position:
        - 0.6229
        - -0.3416
        - 0.2668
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
- name: position
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: frame_position
  frame: tool0
  target: goal
- name: orientation
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: axis_alignment
  frame: tool0
  axis: x
  direction:
  - 0.0
  - 1.0
  - 0.0
- name: posture
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: posture
  q:
  - -2.8
  - -2.0
  - -1.15
  - 0.0
  - 0.0
  - 0.0
  mask:
  - true
  - true
  - true
  - false
  - false
  - false
- type: damping
  name: damping
  kd: 10.0
objectives:
- weight: 1.0
  tolerance: 0.0
  type: target_distance
  frame: tool0
  target: goal
  form: half_squared
- weight: 0.39
  tolerance: 0.0
  type: axis_alignment
  frame: tool0
  axis: x
  direction:
  - 0.0
  - -1.0
  - 0.0
constraints:
- kind: inequality
  gain: 4.0
  bound: -0.1
  inflation: 0.0
  type: clearance
  frame: tool0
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
  method: qp
  solver: daqp
  q_rule: adaptive
  q_fixed: 0.001
  smoothing: 0.1
  smoothing_rule: absolute
  slack_weight: 10000.0
  fixed_weights: null
  bo_evaluations: 20
  bo_init_points: 5
  bo_retune_rate: 10.0
  bo_horizon: 0.15
  weights_file: null
safety:
  escape: false
  escape_metric: inertia
  slide: false
  slide_activation: 0.02
  slide_tasks: null
  slide_descent: true
  slide_circulation: 0.2
  circulation_direction: null
  recover: false
  recover_after: 0.5
  recover_searches: 3
