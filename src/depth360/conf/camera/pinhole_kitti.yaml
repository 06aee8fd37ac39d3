# monodepth2's fixed KITTI camera (Table II/III "known" baselines): its size-relative
# K = [[0.58, 0, 0.5], [0, 1.92, 0.5]] in Depth360's normalised units (fx = 2 * 0.58,
# fy = 2 * 1.92, principal point at the image centre), exact for every input size.
defaults:
  - learned
  - _self_
model: pinhole
pinhole: [1.16, 3.84, 0.0, 0.0]
