# @package _global_
# Table I row `full` at the paper's schedule (_paper_schedule.yaml).
defaults:
  - full
  - _paper_schedule
  - _self_
task_name: paper_full
