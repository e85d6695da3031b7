# NeRF-VINS map updates on the simulated AR-table sequences: the ar_table VIO
# preset plus the map update (server/estimator/map_update.h, map/map_worker.h). Used with
#   nerfvins-run --config config/estimator/ar_table_map.yaml --map MAPDIR ...
# and by the server for map sessions (estimator.default_preset).
base: ar_table.yaml
map:
  baseline_m: 0.10          # the virtual camera 10 cm to the right (paper)
  render_scale: 0.5         # render at half resolution, then upsample
  upsampler: bicubic        # or fsrcnn with fsrcnn_model (../shared/models/fsrcnn)
  every_n_frames: 3         # every 3rd image (~10 Hz): consecutive renders have correlated errors
  descriptor: orb
  max_features: 600
  min_inliers: 8
  sigma_px: 1.5
  sigma_align_rot_deg: 0.0  # the simulator's world is the map's frame
  sigma_align_pos_m: 0.0
  mode: bearing
  synchronous: false
