# J = J_bimg + l_d J_depth + l_f (J_fcl + J_lbl) + l_p J_pose + l_s J_sm (paper values, docs/design.md §1, §4).
# The paper writes 0.85 on L1 / 0.15 on SSIM but follows monodepth2, which puts 0.85 on SSIM.
ssim_weight: 0.85
l1_weight: 0.15
lambda_depth: 1.0
lambda_floor: 0.1
lambda_pose: 1.0
lambda_smooth: 0.001
image: true
depth: true
fcl: true
lbl: true
pose: true
smooth: true
blending: true
automask: false
lbl_camera_grad: true
scales: [0, 1, 2, 3]
# J_bimg at the coarser scales: upsample (monodepth2: compare at full resolution) or pyramid
# (compare images downsampled to each scale: wider basins, ~3x cheaper).
image_scales: upsample
footprint_diameter: 0.5
footprint_points: 1400
depth_l1_weight: 0.1
depth_grad_weight: 1.0
depth_ssim_weight: 1.0
