# @package _global_
# Table I "-- wo J_depth †": the full method without the simulator GT term (and so without simulator
# batches). Median scaled (†): nothing teaches the metric scale.
defaults:
  - full
  - _self_
task_name: ablation_wo_jdepth
loss:
  depth: false
data:
  train_sources: [real]
callbacks:
  model_checkpoint:
    monitor: val/sim/abs_rel_ms
optimized_metric: test/sim/abs_rel_ms
report:
  row: "-- wo J_depth †"
  median_scaled: true
  order: 4
  paper: {abs_rel: 0.377, sq_rel: 0.335, rmse: 0.829, a1: 0.433}
