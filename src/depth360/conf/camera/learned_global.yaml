# The axisymmetric model learned as global parameters of each lens (no camera head): one lens per
# camera, as calibration assumes, shared by every image. A mirrored sample mirrors o_x.
defaults:
  - learned
  - _self_
model: learned_global
