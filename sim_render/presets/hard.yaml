# Hard conditions: dim or glaring light, strong wall reflections, blur, saturated LEDs,
# noisy and compressed frames, more dead LEDs and off rows.
name: hard
camera:
  width: 320
  height: 240
  hfov_deg: [50.0, 75.0]
  pitch_deg: [-20.0, 15.0]
scene:
  n_robots: [2, 8]
  n_in_view: [1, 5]
  n_rats: [0, 3]
  n_grain: [3, 6]
  target_distance_m: [0.1, 4.0]
  p_message: 0.6
  p_off_row: 0.12
  p_dead_led: 0.06
  geometries: [prototype1, prototype2]
lighting:
  ambient: [0.08, 3.0]
  colour_temp_k: [2500, 9000]
  light_elevation_deg: [10, 85]
  diffuse: [0.2, 0.8]
  p_shadow: 0.3
leds:
  gain: [1.0, 40.0]
  bloom: [0.2, 1.2]
  bloom_sigma_px: [1.5, 5.0]
reflection:
  p_glossy: 0.85
  reflectance: [0.3, 0.7]
  blur_px: [0.0, 1.5]         # roughness of the wall finish
  min_wall_fraction: 0.01
sensor:
  exposure: [0.5, 2.0]
  auto_exposure: 0.6
  white_balance: [0.02, 0.2]
  p_motion_blur: 0.6
  blur_px: [1.0, 8.0]
  defocus_px: [0.0, 1.5]
  read_noise: [0.005, 0.03]
  shot_noise: [0.002, 0.01]
  vignetting: [0.1, 0.5]
  p_jpeg: 0.8
  jpeg_quality: [35, 85]
