name: cell-placements
description: >-
  ur5-cell (UR5 on a table reaching between the shelves of a rack, a forearm-sized cylinder sweeping
  across; every movable collision mesh and the self-collision pairs constrained) with the goal anywhere
  between the shelves (0.45-0.65 m in x, 0.35-0.5 m deep in y, 0.2-0.3 m high) and the cylinder starting
  anywhere 0.3-0.45 m out in x and 0.35-0.55 m in y, at 0.3-0.5 m height, sweeping at 5-12 cm/s
  towards the rack, in many episodes ending between the shelves where the arm works.
base: ur5-cell
episodes: 50
seed: 0
vary:
  world.targets.goal.motion.position: {type: uniform, low: [0.45, -0.50, 0.20], high: [0.65, -0.35, 0.30]}
  world.obstacles.forearm.motion.position: {type: uniform, low: [0.30, 0.35, 0.30], high: [0.45, 0.55, 0.50]}
  world.obstacles.forearm.motion.velocity: {type: uniform, low: [0.0, -0.12, 0.0], high: [0.0, -0.05, 0.0]}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [objectives.0.form=norm, tuner.smoothing=0.0, tuner.smoothing_rule=absolute, tasks.3.kd=0.0, safety.escape=false, safety.slide=false, control.singular_damping=0.0]}
  qp-improved-unguarded: {set: [safety.escape=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {set: [safety.escape=true, safety.slide=true]}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {set: [safety.escape=true, safety.slide=true, tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {set: [safety.escape=true, safety.slide=false, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # The same without the cylinder's speed-dependent separation (a fixed 5 cm from its surface).
  qp-improved-fixed-distance: {set: [safety.escape=true, safety.slide=true, constraints.3.separation_time=0.0]}
  # Peers on the same tasks, rows and limits (softprio.peers): Pink barriers and mink collision
  # limits for every clearance and self-collision row (both without the cylinder's velocity).
  pink: {set: [tuner.method=pink]}
  mink: {set: [tuner.method=mink]}
  hqp: {set: [tuner.method=hqp]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
success: {max_violation_m: 0.001, position_m: 0.005, alignment: 0.02}
