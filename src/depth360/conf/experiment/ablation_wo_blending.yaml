# @package _global_
# Table I "-- wo blending in J_bimg": each lens of A reconstructed from the same lens of B only.
defaults:
  - full
  - _self_
task_name: ablation_wo_blending
loss:
  blending: false
report:
  row: "-- wo blending in J_bimg"
  order: 8
  paper: {abs_rel: 0.205, sq_rel: 0.147, rmse: 0.530, a1: 0.702}
