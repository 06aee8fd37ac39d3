# @package _global_
# Table II "ours (known)": the axisymmetric model fixed to monodepth2's pinhole K, KITTI Eigen split.
#   python train.py +experiment=kitti_ours_known data.root=/data/kitti_raw
defaults:
  - _kitti_schedule
  - override /data: kitti
  - override /camera: known_kitti
  - _self_
task_name: kitti_ours_known
optimized_metric: test/kitti/abs_rel_ms
report:                 # read by depth360.results / sweeps/collect.py
  table: II
  row: "Ours (known)"
  median_scaled: true   # Table II is median scaled
  eval_set: kitti
  order: 1
  paper: {abs_rel: 0.115, sq_rel: 0.915, rmse: 4.848, a1: 0.878}
