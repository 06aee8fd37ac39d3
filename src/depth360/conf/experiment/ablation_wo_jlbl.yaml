# @package _global_
# Table I "-- wo J_lbl": the full method without the lower-boundary loss.
defaults:
  - full
  - _self_
task_name: ablation_wo_jlbl
loss:
  lbl: false
report:
  row: "-- wo J_lbl"
  order: 6
  paper: {abs_rel: 0.233, sq_rel: 0.161, rmse: 0.532, a1: 0.665}
