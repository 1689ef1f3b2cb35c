name: talos-placements
description: Random placements of both obstacles of talos-static (Talos upper body, 20 DoF, 10 tasks), each up to 3 cm per axis further from its gripper than in the scene (closer, the start pose would be inside the safety distance of the gripper meshes). Success allows 3 cm at the hands, which hold a grasp orientation as well.
base: talos-static
episodes: 50
seed: 0
vary:
  world.obstacles.ball_left.motion.position: {type: uniform, low: [0.207, 0.244, 0.725], high: [0.237, 0.274, 0.745]}
  world.obstacles.ball_right.motion.position: {type: uniform, low: [0.243, -0.30, 0.675], high: [0.273, -0.27, 0.695]}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [objectives.0.form=norm, objectives.1.form=norm, tuner.smoothing=0.0, tuner.smoothing_rule=absolute, tasks.9.kd=0.0, safety.escape=false, safety.slide=false, control.singular_damping=0.0]}
  qp-improved-unguarded: {set: [safety.escape=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {set: [tuner.method=qp]}
  # qp-improved with hierarchy columns and the priority rule (softprio.hierarchy_columns, issue #31)
  qp-prioritised: {set: [tuner.method=qp, tuner.columns=hierarchy, tuner.q_rule=priority, tuner.smoothing=0]}
  # qp-improved with constrained hierarchy columns (softprio.constrained_columns, issue #31): a strict
  # hierarchy's cascade with the rows at every level as columns, every task pulled to weight 1
  qp-constrained: {set: [tuner.method=qp, safety.slide=false, tuner.columns=constrained, tuner.q_rule=priority, tuner.smoothing=0, tuner.priority_decay=1.0]}
  # Peer: strict priorities (every row hard, then the ten tasks in order), a lexicographic DAQP cascade.
  # (Pink has no counterpart of the gaze task; mink's MuJoCo model cannot weld Talos's floating base.)
  hqp: {set: [tuner.method=hqp]}
  # Offline-learned baseline (refs [10], [14]): α(t) learned by CMA-ES on the nominal scene (no draws,
  # 2400 episodes), replayed unchanged on every random scene.
  learned: {learn: {parameterisation: rbf, basis: 8, population: 16, generations: 150}}
success: {max_violation_m: 0.001, position_m: 0.03, alignment: 0.1}
