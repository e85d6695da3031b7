# Estimator preset for the simulated AR-table sequences: RealSense D455 colour
# camera scaled to 424x240 at 30 Hz, BMI055-class IMU at 400 Hz (noise from
# the Kalibr IMU YAML of the dataset). Keys map 1:1 onto EstimatorOptions
# (server/estimator/options.h); absent keys keep their defaults.
#
# The values below were measured on the simulator's images, not fitted to a
# sequence; see "The ar_table preset" in server/estimator/README.md.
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
  # A 9 px LK window and a 0.2 px forward-backward check: per-track residuals
  # against the true poses (11-image windows, sequence 01) drop from median
  # 0.074 / p90 0.41 px (15 px, 0.5 px) to 0.056 / 0.19 px, and the share of
  # windows above 0.3 px from 14% to 6% (fewer patches straddle an occluding
  # edge); the smaller window is also cheaper.
  window_size: 9
  histogram: equalize
  fb_threshold_px: 0.2
  ransac_threshold_px: 1.0
msckf:
  # The KLT error of good tracks is ~0.06-0.1 px; 0.12 px leaves room for
  # its frame-to-frame correlation (a white model overstates the information
  # of a track). The chi^2 gate is the plain 95% quantile.
  pixel_sigma: 0.12
  chi2_multiplier: 1.0
  min_track_length: 3
  triangulation:
    min_depth: 0.1
    max_depth: 30.0
    max_condition: 10000
    min_parallax_deg: 0.5
slam:
  # Off: a SLAM feature lives for hundreds of images and its KLT track drifts
  # (random walk ~0.1 px per image), which a fixed point with white noise
  # does not model; with 50 white-noise SLAM features the ATE of sequence 01
  # was 3.4 cm against 1.4-2.1 cm without. pixel_drift_sigma models the
  # drift when SLAM features are wanted (1.7 cm on 01 with 50 features and
  # 0.1 px, not better on average).
  max_features: 0
  pixel_sigma: 0.12
  chi2_multiplier: 1.0
initializer:
  window_s: 1.0
  still_accel_std: 0.15
  require_jerk: true
  jerk_accel_std: 0.5
zupt:
  # Every sequence starts still for 4-7 s. Without updates there (no
  # parallax, no MSCKF track triangulates) the velocity, position and tilt
  # uncertainty grows with the bias prior, and the first moving frames lock
  # in 5-10 cm of error even with perfect (simulated) feature measurements.
  # Zero-velocity updates hold the state until the device first moves.
  enabled: true
  only_at_beginning: true
  max_disparity_px: 0.3
  chi2_multiplier: 1.0
  noise_multiplier: 10
