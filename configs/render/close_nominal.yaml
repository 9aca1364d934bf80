# The nominal preset with every robot in view near the camera (towers the frame edge cuts).
preset: nominal
name: close_nominal
scene:
  target_distance_m: [0.1, 0.6]
