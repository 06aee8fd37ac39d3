# @package _global_
# Table I "monodepth2 ‡ †": monodepth2 with the half-sphere camera (eqs. XY_app / xy_app, no camera
# network) trained on the real sequences only: J_bimg without blending (each lens reconstructed from
# the same lens of B) with monodepth2's auto-masking, and J_sm. No J_depth, J_fcl, J_lbl, J_pose.
# Median scaled (†): nothing teaches the metric scale.
defaults:
  - full
  - override /camera: half_sphere
  - _self_
task_name: monodepth2_half_sphere
loss:
  depth: false
  fcl: false
  lbl: false
  pose: false
  blending: false
  automask: true
data:
  train_sources: [real]
callbacks:
  model_checkpoint:
    monitor: val/sim/abs_rel_ms
optimized_metric: test/sim/abs_rel_ms
report:
  row: "monodepth2 ‡ †"
  median_scaled: true
  order: 0
  paper: {abs_rel: 0.586, sq_rel: 1.890, rmse: 1.123, a1: 0.439}
