# paper_eval preset: the shipped map preset, map updates inline (deterministic)
base: /work/main/config/estimator/ar_table_map.yaml
map:
  synchronous: true
