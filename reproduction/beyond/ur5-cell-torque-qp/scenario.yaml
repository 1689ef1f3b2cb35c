name: ur5-cell-torque
description: ur5-cell on MuJoCo physics at torque level (mocap shelves, table and
  cylinder; effort limits as QP rows)
seed: 0
robot:
  name: ur5
  urdf: null
  mesh_dir: null
  acceleration_limit: 10.0
  locked_joints: []
  joint_damping: 0.5
control:
  level: torque
  dt: 0.002
  duration: 10.0
  implementation: auto
  singular_damping: 0.1
  singular_threshold: 0.15
plant:
  type: mujoco
  timestep: 0.0005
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
        - 0.55
        - -0.4
        - 0.25
  obstacles:
    table:
      motion:
        type: static
        position:
        - 0.0
        - 0.0
        - 0.0
      shape: plane
      radius: 0.0
      size: null
      length: null
      rpy:
      - 0.0
      - 0.0
      - 0.0
    shelf_low:
      motion:
        type: static
        position:
        - 0.55
        - -0.5
        - 0.09
      shape: box
      radius: 0.05
      size:
      - 0.3
      - 0.4
      - 0.02
      length: null
      rpy:
      - 0.0
      - 0.0
      - 0.0
    shelf_high:
      motion:
        type: static
        position:
        - 0.55
        - -0.5
        - 0.41
      shape: box
      radius: 0.05
      size:
      - 0.3
      - 0.4
      - 0.02
      length: null
      rpy:
      - 0.0
      - 0.0
      - 0.0
    forearm:
      motion:
        type: linear
        position:
        - 0.35
        - 0.45
        - 0.4
        velocity:
        - 0.0
        - -0.08
        - 0.0
      shape: cylinder
      radius: 0.04
      size: null
      length: 0.3
      rpy:
      - 0.0
      - 1.5707963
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
  bound: -0.02
  inflation: 0.0
  safety_distance: 0.02
  activation: null
  type: collision_clearance
  links:
  - upper_arm*
  - forearm*
  - wrist_*
  - ee_*
  obstacle: table
  measure_from: surface
  separation_time: 0.0
- kind: inequality
  gain: 4.0
  bound: -0.03
  inflation: 0.0
  safety_distance: 0.03
  activation: null
  type: collision_clearance
  links:
  - shoulder*
  - upper_arm*
  - forearm*
  - wrist_*
  - ee_*
  obstacle: shelf_low
  measure_from: surface
  separation_time: 0.0
- kind: inequality
  gain: 4.0
  bound: -0.03
  inflation: 0.0
  safety_distance: 0.03
  activation: null
  type: collision_clearance
  links:
  - shoulder*
  - upper_arm*
  - forearm*
  - wrist_*
  - ee_*
  obstacle: shelf_high
  measure_from: surface
  separation_time: 0.0
- kind: inequality
  gain: 4.0
  bound: -0.05
  inflation: 0.0
  safety_distance: 0.05
  activation: null
  type: collision_clearance
  links:
  - shoulder*
  - upper_arm*
  - forearm*
  - wrist_*
  - ee_*
  obstacle: forearm
  measure_from: surface
  separation_time: 1.0
- kind: inequality
  gain: 4.0
  bound: -0.01
  inflation: 0.0
  safety_distance: 0.01
  activation: null
  type: self_collision
  pairs: srdf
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
