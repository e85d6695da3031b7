# NeRF-VINS map sessions in the realistic world: ar_table_map.yaml's map
# update on ar_table_d455.yaml's filter settings (online extrinsic and
# time-offset calibration, IMU noise x1.5, bias walks x3).
#   nerfvins-run --config config/estimator/ar_table_map_d455.yaml --map MAPDIR ...
# Measured (issue 13, commit aa5861f): the mesh oracle map of
# ar_table_01 on the d455 sims, --init gt --map-mode sync, align none:
# 02 0.129 deg / 0.447 cm (position NEES 31), 04 0.126 deg / 0.809 cm (NEES 25).
base: ar_table_map.yaml
state:
  calibrate_extrinsics: true
  calibrate_time_offset: true
propagator:
  gyro_noise_multiplier: 1.5
  accel_noise_multiplier: 1.5
  gyro_walk_multiplier: 3.0
  accel_walk_multiplier: 3.0
