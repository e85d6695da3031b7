# paper_eval preset: Table I: kaze, rendered at 1/3 and upscaled with FSRCNN x3
base: /work/main/config/estimator/ar_table_map.yaml
map:
  render_scale: 0.3333333333333333
  upsampler: fsrcnn
  fsrcnn_model: /work/shared/models/fsrcnn/FSRCNN_x3.pb
  descriptor: kaze
  synchronous: true
