# @package _global_
# Table I "Our method (full)": the paper's method - the default job (every term of J, blending, real
# sequences + simulator pairs) with the paper's camera, the axisymmetric model predicted per image by
# f_cam (camera=paper_head). Evaluated without median scaling: J_depth teaches the scale. Every other
# Table I row includes this file and overrides only what differs.
#   python train.py +experiment=full            (CPU-sized schedule; add schedule=paper for the paper's)
#   python train.py +experiment=full camera=learned_global report.variant=global_lens
#                                               (Depth360's default camera instead: the `make train` job)
defaults:
  - override /camera: paper_head
  - _self_
task_name: full
optimized_metric: test/sim/abs_rel
report:
  table: I              # every Table I row inherits this (sweeps/collect.py groups by it)
  row: "Our method (full)"
  median_scaled: false  # the † rows of Table I are median scaled
  eval_set: sim         # Table I is computed on the simulator's test environments
  order: 3              # position in Table I
  paper: {abs_rel: 0.198, sq_rel: 0.143, rmse: 0.525, a1: 0.711}
