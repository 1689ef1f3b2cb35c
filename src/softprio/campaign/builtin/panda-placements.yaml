name: panda-placements
description: >-
  panda-static with the obstacle anywhere within 3 cm of the straight hand path (from the start TCP
  (0.307, 0, 0.487) m to the goal (0.35, 0.45, 0.25) m, between 35 % and 80 % of the way): the hand must
  go around it. Scenes whose goal lies inside a safety distance, or where no method reached the goal and a
  posture search found no collision-free posture within the success tolerances, count as unreachable.
base: panda-static
episodes: 50
seed: 0
vary:
  world.obstacles.ball.motion.position:
    {type: near_segment, start: [0.307, 0.0, 0.487], end: [0.35, 0.45, 0.25], s_low: 0.35, s_high: 0.8, radius: 0.03}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [objectives.0.form=norm, objectives.0.tolerance=0.0, tuner.smoothing=0.0, tuner.smoothing_rule=absolute, tasks.7.kd=0.0, safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0]}
  qp-improved-unguarded: {set: [objectives.0.form=half_squared, objectives.0.tolerance=0.0, safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {set: [safety.escape=true, safety.slide=true]}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {set: [safety.escape=true, safety.slide=true, tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {set: [safety.escape=true, safety.slide=false, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # Before the stall recovery (softprio.recovery): escape authority and sliding columns only.
  qp-improved-no-recover: {set: [safety.escape=true, safety.slide=true, safety.recover=false]}
  # Ablations: the earlier half-squared position objective; no descent column.
  qp-improved-half-squared: {set: [objectives.0.form=half_squared, objectives.0.tolerance=0.0]}
  qp-improved-no-descent: {set: [safety.slide_descent=false]}
  # Peer: strict priorities (every row hard, then the tasks in order), a lexicographic DAQP cascade.
  # (Pink cannot run this scene: it has no counterpart of the repulsion tasks.)
  hqp: {set: [tuner.method=hqp]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
success: {max_violation_m: 0.001, position_m: 0.005, alignment: 0.02}
