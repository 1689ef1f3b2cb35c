name: panda-cell
description: Panda on a table reaching between the shelves of a rack while a forearm-sized
  cylinder sweeps through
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
        - 0.45
        - -0.45
        - 0.3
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
        - 0.45
        - -0.55
        - 0.14
      shape: box
      radius: 0.05
      size:
      - 0.4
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
        - 0.45
        - -0.55
        - 0.46
      shape: box
      radius: 0.05
      size:
      - 0.4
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
        - 0.3
        - 0.45
        - 0.55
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
- name: hand_position
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: frame_position
  frame: panda_hand_tcp
  target: goal
- name: hand_forward
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: axis_alignment
  frame: panda_hand_tcp
  axis: z
  direction:
  - 0.0
  - -1.0
  - 0.0
- name: hand_level
  kp: 25.0
  kd: 10.0
  damping: 0.01
  type: axis_alignment
  frame: panda_hand_tcp
  axis: y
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
  - 1.0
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
  - panda_link[2-7]*
  - panda_hand*
  - panda_*finger*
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
  - panda_link[1-7]*
  - panda_hand*
  - panda_*finger*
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
  - panda_link[1-7]*
  - panda_hand*
  - panda_*finger*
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
  - panda_link[1-7]*
  - panda_hand*
  - panda_*finger*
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
