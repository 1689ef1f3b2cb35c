name: talos-placements
description: Random placements of both obstacles of talos-static (Talos upper body, 20 DoF, 10 tasks; ±2 cm per axis each). Success allows 3 cm at the hands, which hold a grasp orientation as well.
base: talos-static
episodes: 20
seed: 0
vary:
  world.obstacles.ball_left.motion.position: {type: uniform, low: [0.19, 0.28, 0.69], high: [0.23, 0.32, 0.73]}
  world.obstacles.ball_right.motion.position: {type: uniform, low: [0.21, -0.34, 0.67], high: [0.25, -0.30, 0.71]}
methods:
  qp: {set: [tuner.method=qp]}
  fixed: {set: [tuner.method=fixed]}
success: {max_violation_m: 0.001, position_m: 0.03, alignment: 0.1}
