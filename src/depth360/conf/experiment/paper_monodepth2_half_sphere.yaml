# @package _global_
# Table I row `monodepth2_half_sphere` at the paper's schedule (_paper_schedule.yaml).
defaults:
  - monodepth2_half_sphere
  - _paper_schedule
  - _self_
task_name: paper_monodepth2_half_sphere
