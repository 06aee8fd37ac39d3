# @package _global_
# Table I "Alhashim et al.": the depth network trained by J_depth alone (Alhashim et al. 2018's loss)
# on the simulator pairs. The half-sphere camera only names a camera for evaluation: no camera
# network is built, and with loss.image and loss.pose off no pose network either. The depth network
# is Depth360's (ResNet-18 encoder) rather than DenseNet-169, so the row compares objectives.
defaults:
  - full
  - override /camera: half_sphere
  - _self_
task_name: alhashim
loss:
  image: false
  depth: true
  fcl: false
  lbl: false
  pose: false
  smooth: false
data:
  train_sources: [sim]
report:
  row: "Alhashim et al."
  order: 2
  paper: {abs_rel: 0.203, sq_rel: 0.154, rmse: 0.542, a1: 0.698}
