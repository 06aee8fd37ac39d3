# @package _global_
# Table I "-- wo J_pose": the full method without the pose loss against the reference velocities.
defaults:
  - full
  - _self_
task_name: ablation_wo_jpose
loss:
  pose: false
report:
  row: "-- wo J_pose"
  order: 9
  paper: {abs_rel: 0.200, sq_rel: 0.145, rmse: 0.532, a1: 0.698}
