# @package _global_
# Table I "Our method (full)": the default configuration (learned axisymmetric camera, every term of J,
# blending, real sequences + simulator pairs). Evaluated without median scaling: J_depth teaches the
# scale. Every other Table I row includes this file and overrides only what differs.
#   python train.py +experiment=full            (CPU-sized schedule; add schedule=paper for the paper's)
task_name: full
optimized_metric: test/sim/abs_rel
report:
  table: I              # every Table I row inherits this (sweeps/collect.py groups by it)
  row: "Our method (full)"
  median_scaled: false  # the † rows of Table I are median scaled
  eval_set: sim         # Table I is computed on the simulator's test environments
  order: 3              # position in Table I
  paper: {abs_rel: 0.198, sq_rel: 0.143, rmse: 0.525, a1: 0.711}
