# Estimator preset for EuRoC MAV (ASL VI sensor): cam0 752x480 at 20 Hz,
# ADIS16448 at 200 Hz. The MAV sits on the ground with its motors running
# before take-off, so "still" allows the vibration (accel std up to ~1.5
# m/s^2 measured on V1_01) and the filter initializes while still (no jerk
# needed) and then holds the pose with zero-velocity updates until it moves.
state:
  max_clones: 11
  fej: true
  measurement_jacobians: observability_constrained
  min_tracked_features: 10
propagator:
  max_imu_gap_s: 1.0
  max_imu_extrapolation_s: 0.01
tracker:
  num_features: 200
  fast_threshold: 20
  grid_cols: 8
  grid_rows: 5
  min_pixel_distance: 20
  pyramid_levels: 3
  window_size: 21
  histogram: equalize
  border_px: 8
  fb_threshold_px: 0.5
  ransac_threshold_px: 1.0
msckf:
  pixel_sigma: 1.0
  chi2_multiplier: 1.0
  min_track_length: 3
  triangulation:
    min_depth: 0.2
    max_depth: 40.0
slam:
  max_features: 50
initializer:
  window_s: 1.0
  still_accel_std: 2.0
  still_gyro_std: 0.2
  require_jerk: false
  sigma_accel_bias: 0.1
zupt:
  enabled: true
  only_at_beginning: false
  max_disparity_px: 1.0
  max_velocity_mps: 0.1
  chi2_multiplier: 0
  noise_multiplier: 50
  velocity_sigma: 0.01
