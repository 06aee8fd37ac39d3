# @package _global_
# Table I row `alhashim` at the paper's schedule (_paper_schedule.yaml).
defaults:
  - alhashim
  - _paper_schedule
  - _self_
task_name: paper_alhashim
