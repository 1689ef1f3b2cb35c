name: static-placements
description: Random obstacle placements near the path of paper-static (±6 cm per axis around the scene's obstacle).
base: paper-static
episodes: 50
seed: 0
vary:
  world.obstacles.ball.motion.position: {type: uniform, low: [0.515, -0.26, 0.365], high: [0.635, -0.14, 0.485]}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [tuner.method=qp]}
  qp-improved-unguarded: {scenario: paper-static-improved, set: [safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {scenario: paper-static-improved}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {scenario: paper-static-improved, set: [tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {scenario: paper-static-improved, set: [safety.slide=false, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # Peers on the improved scene's tasks, rows and limits (softprio.peers).
  pink: {scenario: paper-static-improved, set: [tuner.method=pink]}
  mink: {scenario: paper-static-improved, set: [tuner.method=mink]}
  hqp: {scenario: paper-static-improved, set: [tuner.method=hqp]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
  # The paper's per-tick Bayesian-optimisation baseline (Sec. III-C) on the faithful scene: 20 GP-UCB
  # evaluations of the forecast objectives every 10 ticks (10 Hz), 0.15 s ahead.
  bo: {set: [tuner.method=bo]}
