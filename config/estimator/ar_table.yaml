# Estimator preset for the simulated AR-table sequences: RealSense D455 colour
# camera scaled to 424x240 at 30 Hz, BMI055-class IMU at 400 Hz (noise from
# the Kalibr IMU YAML of the dataset). Keys map 1:1 onto EstimatorOptions
# (server/estimator/options.h); absent keys keep their defaults.
state:
  max_clones: 11
  fej: true
  measurement_jacobians: observability_constrained
  calibrate_extrinsics: false
  calibrate_time_offset: false
  min_tracked_features: 10
propagator:
  max_imu_gap_s: 1.0
  max_imu_extrapolation_s: 0.01
tracker:
  num_features: 200
  fast_threshold: 20
  grid_cols: 8
  grid_rows: 5
  min_pixel_distance: 10
  pyramid_levels: 3
  window_size: 15
  histogram: equalize
  fb_threshold_px: 0.5
  ransac_threshold_px: 1.0
msckf:
  pixel_sigma: 1.0
  chi2_multiplier: 1.0
  min_track_length: 3
  triangulation:
    min_depth: 0.1
    max_depth: 30.0
    max_condition: 10000
    min_parallax_deg: 0.5
slam:
  max_features: 50
  pixel_sigma: 1.0
  chi2_multiplier: 1.0
initializer:
  window_s: 1.0
  still_accel_std: 0.15
  require_jerk: true
  jerk_accel_std: 0.5
zupt:
  enabled: false
