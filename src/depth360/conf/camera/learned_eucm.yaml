# A learnable extended unified camera model (EUCM: fx fy cx cy alpha beta) per lens, as TRI's vidar learns its cameras: a parametric baseline for the
# axisymmetric model (depth360.cameras.parametric).
defaults:
  - learned
  - _self_
model: learned_eucm
