name: static-placements-whole-arm
description: >-
  paper-static-whole-arm (tool point and three arm capsules kept 0.1 m away) with the obstacle anywhere
  within 3 cm of the straight tool path (from the start (0.601, 0.011, 0.567) m to the goal
  (0.6, -0.5, 0.11) m, between 30 % and 75 % of the way).
base: paper-static-whole-arm
episodes: 50
seed: 0
vary:
  world.obstacles.ball.motion.position:
    {type: near_segment, start: [0.601, 0.011, 0.567], end: [0.6, -0.5, 0.11], s_low: 0.3, s_high: 0.75, radius: 0.03}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [objectives.0.form=norm, tuner.smoothing=0.0, tuner.smoothing_rule=absolute, tasks.3.kd=0.0, safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0]}
  qp-improved-unguarded: {set: [safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {set: [safety.escape=true, safety.slide=true]}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {set: [safety.escape=true, safety.slide=true, tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {set: [safety.escape=true, safety.slide=false, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # Before the stall recovery (softprio.recovery): escape authority and sliding columns only.
  qp-improved-no-recover: {set: [safety.escape=true, safety.slide=true, safety.recover=false]}
  # Ablation: escape and sliding on, the earlier absolute smoothing.
  qp-improved-absolute-smoothing: {set: [tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  # The same controller protecting hand-placed capsules instead of the meshes (margins are
  # still measured on the meshes).
  qp-improved-capsules: {scenario: paper-static-whole-arm-capsules, set: [safety.escape=true, safety.slide=true]}
  # Ablation: sliding columns without the objectives' descent column.
  qp-improved-no-descent: {set: [safety.slide_descent=false]}
  # Peer: Pink's IK (fixed costs, posture as a 1e-3 regulariser) with every clearance row as a
  # Pink barrier and the same joint position, velocity and acceleration limits (softprio.peers).
  pink: {set: [tuner.method=pink]}
  # Peer: mink's IK on the MuJoCo model of the same URDF, every clearance row a CollisionAvoidanceLimit.
  mink: {set: [tuner.method=mink]}
  # Peer: strict priorities (every row hard, then the tasks in order), a lexicographic DAQP cascade.
  hqp: {set: [tuner.method=hqp]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
success: {max_violation_m: 0.001, position_m: 0.005, alignment: 0.02}
