# A learnable unified camera model (UCM: fx fy cx cy alpha) per lens, as TRI's vidar learns its cameras: a parametric baseline for the
# axisymmetric model (depth360.cameras.parametric).
defaults:
  - learned
  - _self_
model: learned_ucm
