# @package _global_
# Table I row `ablation_wo_blending` at the paper's schedule (_paper_schedule.yaml).
defaults:
  - ablation_wo_blending
  - _paper_schedule
  - _self_
task_name: paper_ablation_wo_blending
