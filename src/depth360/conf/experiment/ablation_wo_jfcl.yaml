# @package _global_
# Table I "-- wo J_fcl": the full method without the footprint consistency loss.
defaults:
  - full
  - _self_
task_name: ablation_wo_jfcl
loss:
  fcl: false
report:
  row: "-- wo J_fcl"
  order: 7
  paper: {abs_rel: 0.216, sq_rel: 0.151, rmse: 0.530, a1: 0.684}
