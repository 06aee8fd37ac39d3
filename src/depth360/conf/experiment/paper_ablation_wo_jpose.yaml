# @package _global_
# Table I row `ablation_wo_jpose` at the paper's schedule (_paper_schedule.yaml).
defaults:
  - ablation_wo_jpose
  - _paper_schedule
  - _self_
task_name: paper_ablation_wo_jpose
