# A learnable double sphere camera (DS: fx fy cx cy xi alpha) per lens, as TRI's vidar learns its cameras: a parametric baseline for the
# axisymmetric model (depth360.cameras.parametric).
defaults:
  - learned
  - _self_
model: learned_ds
