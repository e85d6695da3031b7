# paper_eval preset: the shipped map preset, map updates on the worker thread (real time)
base: /work/main/config/estimator/ar_table_map.yaml
map:
  synchronous: false
