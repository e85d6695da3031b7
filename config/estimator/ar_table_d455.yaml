# The ar_table preset for the realistic world (`nerfvins-sim --realism d455`)
# and for a real D455 rig: a user's Kalibr calibration is off by ~0.3 deg /
# 3 mm / 2 ms, and Allan-variance noise figures understate in-motion noise.
#   * online extrinsic and time-offset calibration;
#   * IMU white noise x1.5 and bias random walks x3 over the Kalibr figures.
# Measured (issue 13; binaries of 8d841ca for 02-03 and a5c5d81 for 04, the
# same VIO code; 2-core VM): d455 sims of ar_table_02..04 (seed 1),
# whole sequences, `nerfvins-run --init gt|static`, `nerfvins-eval --align
# posyaw`; rot deg / pos cm, then the position NEES (3-DoF, expect 3):
#
#   sequence, init     ar_table.yaml               this preset
#   02 gt              0.63 / 2.29, NEES 32        0.28 / 1.03, NEES 3.6
#   02 static          0.71 / 1.94, NEES 20        0.26 / 1.17, NEES 4.2
#   03 gt              0.70 / 3.89, NEES 41        0.33 / 4.73, NEES 46
#   03 static          0.74 / 4.34, NEES 33        0.39 / 2.63, NEES 11
#   04 gt              0.57 / 3.24, NEES 25        0.39 / 2.69, NEES 21
#   04 static          0.45 / 2.79, NEES 11        0.29 / 2.63, NEES 5.9
#
# Orientation NEES: 349-717 with ar_table.yaml; here it stays at 23-41
# (expect 3): the filter is overconfident in rotation (12-15 even in the
# clean world with ar_table.yaml); see the estimator README. In the clean world this preset is not better (clean 03
# --init gt: 0.50 deg / 2.57 cm against 0.25 deg / 2.63 cm), so
# ar_table.yaml stays the clean preset.
base: ar_table.yaml
state:
  calibrate_extrinsics: true
  calibrate_time_offset: true
propagator:
  gyro_noise_multiplier: 1.5
  accel_noise_multiplier: 1.5
  gyro_walk_multiplier: 3.0
  accel_walk_multiplier: 3.0
