# @package _global_
# Table III "ours (learned)": learned axisymmetric camera on KITTI odometry 00-08, ATE on 09 and 10.
#   python train.py +experiment=kitti_odom_ours_learned data.root=/data/kitti_odometry
defaults:
  - _kitti_schedule
  - override /data: kitti_odom
  - override /camera: learned
  - _self_
task_name: kitti_odom_ours_learned
optimized_metric: test/odom_09/ate_mean
report:                 # read by depth360.results / sweeps/collect.py
  table: III
  row: "Ours (learned)"
  median_scaled: false   # ATE: one scale per snippet
  eval_set: odom_09
  order: 1
  paper: {odom_09_ate_mean: 0.0134, odom_09_ate_std: 0.0068, odom_10_ate_mean: 0.0134, odom_10_ate_std: 0.0084}
camera:
  r_range: [0.5, 6.0]
callbacks:
  model_checkpoint:
    monitor: null        # no validation set: keep the last epoch
