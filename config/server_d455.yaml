# Variant with the AR-table D455 calibration configured on the server
# (SessionOpen.calibration_name: d455). Needs the shared data folder next to
# the repository (../shared).
listen: "127.0.0.1:0"
plugins:
  default_descriptor: ""
calibrations:
  d455:
    camchain: ../../shared/data/calib/ar_table_d455/kalibr_camchain_imucam_raw.yaml
    imu: ../../shared/data/calib/ar_table_d455/kalibr_imu_chain.yaml
    camera: cam0
log_level: info
