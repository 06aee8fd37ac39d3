# The default camera: the axisymmetric model learned as global parameters of each lens (no camera
# head): one lens per camera, as calibration assumes, shared by every image. A mirrored sample mirrors
# o_x. Its rate and warm-up: conf/camera_optim/learned_global.yaml (docs/lens.md, "Rung e").
defaults:
  - learned
  - _self_
model: learned_global
