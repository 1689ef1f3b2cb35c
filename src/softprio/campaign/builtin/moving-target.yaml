name: moving-target
description: Random target motions near p* (seeded per episode) at random speeds and camera noise levels.
base: paper-dynamic-target
episodes: 50
seed: 0
duration: 10.0
vary:
  world.targets.goal.motion.speed: {type: uniform, low: 0.03, high: 0.08}
  sensor.noise_std: {type: uniform, low: 0.0, high: 0.003}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [tuner.method=qp]}
  qp-improved-unguarded: {scenario: paper-dynamic-target-improved, set: [safety.escape=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {scenario: paper-dynamic-target-improved}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {scenario: paper-dynamic-target-improved, set: [tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {scenario: paper-dynamic-target-improved, set: [safety.slide=false, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # Peers on the improved scene's tasks, rows and limits (softprio.peers).
  pink: {scenario: paper-dynamic-target-improved, set: [tuner.method=pink]}
  mink: {scenario: paper-dynamic-target-improved, set: [tuner.method=mink]}
  hqp: {scenario: paper-dynamic-target-improved, set: [tuner.method=hqp]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
  # The paper's per-tick Bayesian-optimisation baseline (Sec. III-C) on the faithful scene: 20 GP-UCB
  # evaluations of the forecast objectives every 10 ticks (10 Hz), 0.15 s ahead.
  bo: {set: [tuner.method=bo]}
success: {max_violation_m: 0.001, position_m: 0.03, alignment: 0.05}
