# Nominal conditions: office light, matte-to-satin walls, mild sensor effects.
# Every [low, high] pair is a range drawn per scene (lighting, reflection) or per frame.
name: nominal
camera:
  width: 320
  height: 240
  hfov_deg: [54.0, 66.0]      # OV5647 ~54 deg, Pi Camera v3 ~66 deg
  pitch_deg: [-12.0, 8.0]
scene:
  n_robots: [1, 6]
  n_in_view: [1, 4]
  n_rats: [0, 3]
  n_grain: [2, 6]
  target_distance_m: [0.1, 3.0]
  p_message: 0.6
  p_off_row: 0.08
  p_dead_led: 0.02
  geometries: [prototype1, prototype2]
lighting:
  ambient: [0.6, 1.4]
  colour_temp_k: [3500, 6500]
  light_elevation_deg: [35, 85]
  diffuse: [0.3, 0.6]
  p_shadow: 0.0
leds:
  gain: [2.0, 10.0]
  bloom: [0.1, 0.4]
  bloom_sigma_px: [1.5, 3.0]
reflection:
  p_glossy: 0.5
  reflectance: [0.1, 0.35]
  blur_px: [0.5, 2.0]         # roughness of the wall finish
  min_wall_fraction: 0.01
sensor:
  exposure: [0.8, 1.25]
  auto_exposure: 0.7
  white_balance: [0.0, 0.06]
  p_motion_blur: 0.25
  blur_px: [0.0, 3.0]
  defocus_px: [0.0, 0.6]
  read_noise: [0.002, 0.01]
  shot_noise: [0.0005, 0.003]
  vignetting: [0.0, 0.3]
  p_jpeg: 0.5
  jpeg_quality: [70, 95]
