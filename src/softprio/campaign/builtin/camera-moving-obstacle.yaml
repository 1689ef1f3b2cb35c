name: camera-moving-obstacle
description: Random AGV paths (seeded per episode) at random speeds, the AGV seen either by the numeric camera model (30 Hz, 2 mm noise, 30 ms) or through its marker in rendered 640×480 frames (occlusion by the arm included).
base: paper-dynamic-obstacle-camera
# Each rendered episode draws 300 frames (tens of ms each on a CPU).
episodes: 50
seed: 0
duration: 10.0
vary:
  world.obstacles.agv.motion.speed: {type: uniform, low: 0.1, high: 0.2}
methods:
  # The same controller and scene; only the sensing differs.
  numeric-camera: {scenario: paper-dynamic-obstacle-improved}
  image-camera: {}
  # The dead stop instead of the retreat while the AGV is unseen for more than 0.5 s.
  image-camera-brake: {set: [sensor.camera.blind.hold=brake]}
success: {max_violation_m: 0.001, position_m: 0.05, alignment: 0.05}
