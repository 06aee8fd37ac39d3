# Table II "ours (known)": monodepth2's KITTI pinhole K as a fixed axisymmetric camera
# (depth360.cameras.axisymmetric_from_lens: equal-interval b, h, r, o from the lens; r = (1.20, 3.97)).
# fov_deg covers the image corners (Lens.pinhole_from_K gives 84.009 deg for this K).
defaults:
  - learned
  - _self_
model: known
known:
  front: {family: pinhole, fx: 1.16, fy: 3.84, cx: 0.0, cy: 0.0, fov_deg: 84.01, k: []}
