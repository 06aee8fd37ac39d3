# @package _global_
# Table II "ours (learned)": the learnable axisymmetric camera, KITTI Eigen split. KITTI's K needs
# r = (1.20, 3.97) at h_0 = 0.97 (cameras/known.py's reference radius), hence the wide r_range.
#   python train.py +experiment=kitti_ours_learned data.root=/data/kitti_raw
defaults:
  - _kitti_schedule
  - override /data: kitti
  - override /camera: learned
  - _self_
task_name: kitti_ours_learned
optimized_metric: test/kitti/abs_rel_ms
report:                 # read by depth360.results / sweeps/collect.py
  table: II
  row: "Ours (learned)"
  median_scaled: true   # Table II is median scaled
  eval_set: kitti
  order: 2
  paper: {abs_rel: 0.113, sq_rel: 0.885, rmse: 4.829, a1: 0.878}
camera:
  r_range: [0.5, 6.0]
