# @package _global_
# Table II "monodepth2 (known)": the pinhole model with monodepth2's fixed K, KITTI Eigen split.
#   python train.py +experiment=kitti_monodepth2_pinhole data.root=/data/kitti_raw
defaults:
  - _kitti_schedule
  - override /data: kitti
  - override /camera: pinhole_kitti
  - _self_
task_name: kitti_monodepth2_pinhole
optimized_metric: test/kitti/abs_rel_ms
report:                 # read by depth360.results / sweeps/collect.py
  table: II
  row: "monodepth2 (known)"
  median_scaled: true   # Table II is median scaled
  eval_set: kitti
  order: 0
  paper: {abs_rel: 0.115, sq_rel: 0.903, rmse: 4.864, a1: 0.877}
