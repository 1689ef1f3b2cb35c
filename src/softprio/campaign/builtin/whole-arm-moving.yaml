name: whole-arm-moving
description: >-
  paper-static-whole-arm (tool point and three arm capsules kept 0.1 m away) with the obstacle on a
  circle through the arm's path - radius 0.05-0.15 m, 0.3-1.5 rad/s, a random plane and phase, the
  circle's centre between 30 % and 70 % of the straight tool path - seen exactly, or by a 30 Hz camera
  with 2 mm noise and 30 ms latency (line-fit estimator); both improved variants enforce a 10 mm inflation
  against those sensing errors. Success: no violation beyond 1 mm, and within
  3 cm / 0.05 of the goal at the end (the obstacle keeps crossing the path).
base: paper-static-whole-arm
episodes: 50
seed: 0
duration: 10.0
set:
  - "world.obstacles.ball.motion={type: circular, center: [0.6, -0.25, 0.35], radius: 0.1, rate: 1.0}"
vary:
  world.obstacles.ball.motion.center: {type: uniform, low: [0.55, -0.35, 0.25], high: [0.65, -0.15, 0.43]}
  world.obstacles.ball.motion.radius: {type: uniform, low: 0.05, high: 0.15}
  world.obstacles.ball.motion.rate: {type: uniform, low: 0.3, high: 1.5}
  world.obstacles.ball.motion.normal: {type: normal, mean: [0.0, 0.0, 0.0], std: [1.0, 1.0, 1.0]}
  world.obstacles.ball.motion.phase: {type: uniform, low: 0.0, high: 6.283185307179586}
  sensor:
    type: choice
    values:
      - {rate: null, noise_std: 0.0, latency: 0.0}
      - {rate: 30.0, noise_std: 0.002, latency: 0.03, estimator: linear_fit}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [objectives.0.form=norm, tuner.smoothing=0.0, tuner.smoothing_rule=absolute, tasks.3.kd=0.0, safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0]}
  qp-improved-unguarded: {set: [safety.escape=false, safety.recover=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1, constraints.0.inflation=0.01, constraints.1.inflation=0.01]}
  qp-improved: {set: [safety.escape=true, safety.slide=true, constraints.0.inflation=0.01, constraints.1.inflation=0.01]}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {set: [safety.escape=true, safety.slide=true, constraints.0.inflation=0.01, constraints.1.inflation=0.01, tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {set: [safety.escape=true, safety.slide=false, constraints.0.inflation=0.01, constraints.1.inflation=0.01, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # Peers with the improved QP's inflations (softprio.peers; Pink's barriers and mink's limits
  # have no obstacle-velocity term).
  pink: {set: [tuner.method=pink, constraints.0.inflation=0.01, constraints.1.inflation=0.01]}
  mink: {set: [tuner.method=mink, constraints.0.inflation=0.01, constraints.1.inflation=0.01]}
  hqp: {set: [tuner.method=hqp, constraints.0.inflation=0.01, constraints.1.inflation=0.01]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
success: {max_violation_m: 0.001, position_m: 0.03, alignment: 0.05}
