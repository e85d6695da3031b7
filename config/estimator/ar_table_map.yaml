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
  # Match noise and the track association (server/estimator/README.md, "Map-match
  # noise, gating and the KLT offset"); the defaults, spelled out:
  track_association_px: 2.0     # a live keypoint this near a KLT feature joins its track
  move_onto_track: true         # ...and the rendered coordinate is shifted onto that feature
  track_offset_rel_sigma: 0.1   # noise of that shift, relative to its length
  keypoint_scale_noise: true    # sigma_px times the keypoint's detection scale
  live_sigma_px: 0.0            # 0: the live keypoint's own sigma (above); > 0: fixed, px
