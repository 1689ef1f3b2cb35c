name: paper-dynamic-obstacle-improved
description: paper-dynamic-obstacle with softprio's improvements (latency-compensating
  estimator, constraint inflation, half-squared objective, alpha smoothing)
seed: 0
robot:
  name: ur5
  urdf: null
  mesh_dir: null
  acceleration_limit: 10.0
  locked_joints: []
  joint_damping: null
control:
  level: velocity
  dt: 0.01
  duration: 20.0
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
    agv:
      motion:
        type: random_walk
        start:
        - 0.85
        - -0.3
        - 0.02
        low:
        - 0.45
        - -0.6
        - 0.0
        high:
        - 0.85
        - -0.15
        - 0.05
        speed: 0.15
        pause: 0.0
        seed: null
      shape: sphere
      radius: 0.05
      size: null
      length: null
      rpy:
      - 0.0
      - 0.0
      - 0.0
sensor:
  rate: 30.0
  noise_std: 0.002
  latency: 0.03
  estimator: linear_fit
  window: 6
tasks:
- name: position
  kp: 2.0
  kd: 10.0
  damping: 0.01
  type: frame_position
  frame: tool0
  target: goal
- name: orientation
  kp: 2.0
  kd: 10.0
  damping: 0.01
  type: axis_alignment
  frame: tool0
  axis: x
  direction:
  - 0.0
  - 1.0
  - 0.0
- name: joint4_repulsion
  kp: 2.0
  kd: 10.0
  damping: 0.01
  type: repulsion
  frame: wrist_1_joint
  obstacle: agv
  distance: 0.15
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
  inflation: 0.035
  type: clearance
  frame: wrist_1_joint
  obstacle: agv
  safety_distance: 0.1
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
