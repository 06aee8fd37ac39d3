# @package _global_
# Table I row `ablation_wo_cam_model` at the paper's schedule (_paper_schedule.yaml).
defaults:
  - ablation_wo_cam_model
  - _paper_schedule
  - _self_
task_name: paper_ablation_wo_cam_model
