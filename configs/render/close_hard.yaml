# The hard preset with every robot in view near the camera (towers the frame edge cuts).
preset: hard
name: close_hard
scene:
  target_distance_m: [0.1, 0.6]
