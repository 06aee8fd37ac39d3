# @package _global_
# Self-supervision ladder, rung c without the floor losses: what J_fcl + J_lbl buy on the reflective
# floor (compare the floor rows with selfsup_real_domain).
#   python train.py +experiment=selfsup_real_domain_wo_jfloor
defaults:
  - selfsup_real_domain
  - _self_
task_name: selfsup_real_domain_wo_jfloor
loss:
  fcl: false
  lbl: false
report:
  row: "c: rung b on the real domain, wo J_fcl + J_lbl"
  order: 3
