name: torque-placements
description: Random obstacle placements for ur5-static-torque (UR5 on MuJoCo at torque level, whole-arm clearance; ±4 cm per axis around the scene's obstacle). Clearance is also measured by MuJoCo and robot-obstacle contacts are counted.
base: ur5-static-torque
episodes: 50
seed: 0
vary:
  world.obstacles.ball.motion.position: {type: uniform, low: [0.535, -0.24, 0.385], high: [0.615, -0.16, 0.465]}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [objectives.0.form=norm, tuner.smoothing=0.0, tuner.smoothing_rule=absolute, tasks.3.kd=0.0, safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0]}
  qp-improved-unguarded: {set: [safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {set: [tuner.method=qp]}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {set: [tuner.method=qp, tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {set: [tuner.method=qp, safety.slide=false, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # Peer: strict priorities at torque level (every row hard, the effort limits among them, then the
  # tasks in order), a lexicographic DAQP cascade. (Pink and mink are velocity IKs: no torque level.)
  hqp: {set: [tuner.method=hqp]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
