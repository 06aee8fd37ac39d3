# monodepth2 baseline's half-sphere model (eqs. XY_app / xy_app): no camera network.
defaults:
  - learned
  - _self_
model: half_sphere
