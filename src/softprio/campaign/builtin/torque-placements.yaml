name: torque-placements
description: Random obstacle placements for ur5-static-torque (UR5 on MuJoCo at torque level, whole-arm clearance; ±4 cm per axis around the scene's obstacle). Clearance is also measured by MuJoCo and robot-obstacle contacts are counted.
base: ur5-static-torque
episodes: 20
seed: 0
vary:
  world.obstacles.ball.motion.position: {type: uniform, low: [0.535, -0.24, 0.385], high: [0.615, -0.16, 0.465]}
methods:
  qp: {set: [tuner.method=qp]}
  fixed: {set: [tuner.method=fixed]}
