# @package _global_
# Table I "monodepth2 with SGT ‡": the monodepth2 baseline above plus J_depth on the simulator pairs.
# Evaluated without median scaling (the simulator GT teaches the scale).
defaults:
  - monodepth2_half_sphere
  - _self_
task_name: monodepth2_half_sphere_sgt
loss:
  depth: true
data:
  train_sources: [real, sim]
callbacks:
  model_checkpoint:
    monitor: val/sim/abs_rel
optimized_metric: test/sim/abs_rel
report:
  row: "monodepth2 with SGT ‡"
  median_scaled: false
  order: 1
  paper: {abs_rel: 0.228, sq_rel: 0.162, rmse: 0.535, a1: 0.664}
