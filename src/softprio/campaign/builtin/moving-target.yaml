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
  qp-improved-before: {scenario: paper-dynamic-target-improved, set: [safety.escape=false, safety.slide=false, control.singular_damping=0.0, tuner.smoothing_rule=absolute, tuner.smoothing=0.1]}
  qp-improved: {scenario: paper-dynamic-target-improved}
success: {max_violation_m: 0.001, position_m: 0.03, alignment: 0.05}
