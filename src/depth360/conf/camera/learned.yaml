# The paper's learnable axisymmetric camera, predicted per image by f_cam (paper_head.yaml names it
# explicitly; Table I's rows use it). Every key and its default is depth360.config.CameraConfig (the
# schema); the other camera files start from this one.
defaults:
  - /schema/camera@_here_
  - _self_
model: learned
