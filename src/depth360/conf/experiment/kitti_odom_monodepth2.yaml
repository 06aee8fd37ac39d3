# @package _global_
# Table III "monodepth2": the pinhole model with monodepth2's fixed K on KITTI odometry 00-08,
# ATE on 09 and 10.
#   python train.py +experiment=kitti_odom_monodepth2 data.root=/data/kitti_odometry
defaults:
  - _kitti_schedule
  - override /data: kitti_odom
  - override /camera: pinhole_kitti
  - _self_
task_name: kitti_odom_monodepth2
optimized_metric: test/odom_09/ate_mean
report:                 # read by depth360.results / sweeps/collect.py
  table: III
  row: "monodepth2 (known)"
  median_scaled: false   # ATE: one scale per snippet
  eval_set: odom_09
  order: 0
  paper: {odom_09_ate_mean: 0.017, odom_09_ate_std: 0.008, odom_10_ate_mean: 0.015, odom_10_ate_std: 0.010}
callbacks:
  model_checkpoint:
    monitor: null        # no validation set: keep the last epoch
