name: moving-obstacle
description: Random AGV-like obstacle motions (seeded per episode) at random speeds, seen by the 30 Hz camera of paper-dynamic-obstacle.
base: paper-dynamic-obstacle
episodes: 50
seed: 0
duration: 10.0
vary:
  world.obstacles.agv.motion.speed: {type: uniform, low: 0.1, high: 0.2}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [tuner.method=qp]}
  qp-improved-unguarded: {scenario: paper-dynamic-obstacle-improved, set: [safety.escape=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.02, constraints.0.inflation=0.015]}
  qp-improved: {scenario: paper-dynamic-obstacle-improved}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {scenario: paper-dynamic-obstacle-improved, set: [tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {scenario: paper-dynamic-obstacle-improved, set: [safety.slide=false, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # Peer: strict priorities (every row hard, then the tasks in order), a lexicographic DAQP cascade.
  # (Pink and mink cannot run this scene: they have no counterpart of the joint-4 repulsion task.)
  hqp: {scenario: paper-dynamic-obstacle-improved, set: [tuner.method=hqp]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
  # The paper's per-tick Bayesian-optimisation baseline (Sec. III-C) on the faithful scene: 20 GP-UCB
  # evaluations of the forecast objectives every 10 ticks (10 Hz), 0.15 s ahead.
  bo: {set: [tuner.method=bo]}
success: {max_violation_m: 0.001, position_m: 0.05, alignment: 0.05}
