name: moving-obstacle
description: Random AGV-like obstacle motions (seeded per episode) at random speeds, seen by the 30 Hz camera of paper-dynamic-obstacle.
base: paper-dynamic-obstacle
episodes: 20
seed: 0
duration: 10.0
vary:
  world.obstacles.agv.motion.speed: {type: uniform, low: 0.1, high: 0.2}
methods:
  qp: {set: [tuner.method=qp]}
  qp-improved: {scenario: paper-dynamic-obstacle-improved}
  fixed: {set: [tuner.method=fixed]}
success: {max_violation_m: 0.001, position_m: 0.05, alignment: 0.05}
