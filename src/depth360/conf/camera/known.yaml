# A calibrated lens in the axisymmetric model ("known" rows): equal-interval b, fixed h, r, o.
# Give one Lens dict per lens (depth360.cameras.Lens.to_dict(), e.g. from a camera.json).
defaults:
  - learned
  - _self_
model: known
known:
  front: {family: equidistant, fx: 0.6366, fy: 0.6366, cx: 0.0, cy: 0.0, fov_deg: 180.0, k: []}
  back: {family: equidistant, fx: 0.6366, fy: 0.6366, cx: 0.0, cy: 0.0, fov_deg: 180.0, k: []}
