# @package _global_
# Table II "ours (learned) †": trained on KITTI + Cityscapes + bike + GS front fisheye (each fitted to
# 640x192), evaluated on the KITTI Eigen test split.
#   python train.py +experiment=kitti_ours_learned_mixed data.kitti_root=/data/kitti_raw \
#     data.cityscapes_root=/data/cityscapes data.folder_roots=[/data/bike] data.gs_root=/data/gs
defaults:
  - _kitti_schedule
  - override /data: mixed
  - override /camera: learned
  - _self_
task_name: kitti_ours_learned_mixed
optimized_metric: test/kitti/abs_rel_ms
report:                 # read by depth360.results / sweeps/collect.py
  table: II
  row: "Ours (learned) †"
  median_scaled: true   # Table II is median scaled
  eval_set: kitti
  order: 3
  paper: {abs_rel: 0.109, sq_rel: 0.826, rmse: 4.702, a1: 0.884}
camera:
  r_range: [0.5, 6.0]
