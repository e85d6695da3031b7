# paper_eval preset: the 2D-3D constraint from the rendered depth (beyond the paper)
base: /work/main/config/estimator/ar_table_map.yaml
map:
  mode: bearing_depth
  synchronous: true
