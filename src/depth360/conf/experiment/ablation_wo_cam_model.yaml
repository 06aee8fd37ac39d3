# @package _global_
# Table I "-- wo our cam. model ‡": the full method with the half-sphere camera instead of the
# learnable axisymmetric model (no camera network).
defaults:
  - full
  - override /camera: half_sphere
  - _self_
task_name: ablation_wo_cam_model
report:
  row: "-- wo our cam. model ‡"
  order: 5
  paper: {abs_rel: 0.248, sq_rel: 0.179, rmse: 0.548, a1: 0.646}
