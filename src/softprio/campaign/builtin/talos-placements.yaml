name: talos-placements
description: Random placements of both obstacles of talos-static (Talos upper body, 20 DoF, 10 tasks; ±2 cm per axis each). Success allows 3 cm at the hands, which hold a grasp orientation as well.
base: talos-static
episodes: 50
seed: 0
vary:
  world.obstacles.ball_left.motion.position: {type: uniform, low: [0.19, 0.28, 0.69], high: [0.23, 0.32, 0.73]}
  world.obstacles.ball_right.motion.position: {type: uniform, low: [0.21, -0.34, 0.67], high: [0.25, -0.30, 0.71]}
methods:
  fixed: {set: [tuner.method=fixed]}
  qp-faithful: {set: [objectives.0.form=norm, objectives.1.form=norm, tuner.smoothing=0.0, tuner.smoothing_rule=absolute, tasks.9.kd=0.0, safety.escape=false, safety.slide=false, control.singular_damping=0.0]}
  qp-improved-before: {set: [safety.escape=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {set: [tuner.method=qp]}
success: {max_violation_m: 0.001, position_m: 0.03, alignment: 0.1}
