_target_: depth360.module.Depth360Module
lens_size: ${data.lens_size}
n_lenses: 2
num_layers: 18
# Local torchvision ResNet weights (.pth); null = random init. Nothing is ever downloaded.
depth_weights: null
pose_weights: null
min_depth: 0.1
max_depth: 20.0
# What f_depth predicts: range (distance along the ray; the fisheye default - Z tends to 0 at the
# 90-degree rim, where min_depth would clamp valid GT) or z (the paper's / monodepth2's Z-depth).
depth_output: range
# The untrained network's depth (m, in depth_output's sense): about the median range of indoor
# scenes, so the first warps are at a plausible scale; null = monodepth2's init (~2 x min_depth).
init_depth: 2.0
pose_input: spherical
# The pose net's input resized by this factor (1 = the paper's full resolution).
pose_input_scale: 1.0
# net (f_pose, the paper) or reference (T_AB from the integrated velocities: the ladder's rung a).
pose_source: net
# Camera rig: null = the dataset's (dataset.yaml `rig`); an override {h_cam, l_cam, back_offset}
# that differs from the data's is an error (train.yaml `rig_mismatch`).
rig: null
camera: ${camera}
loss: ${loss}
optim:
  lr: 1.0e-4
  weight_decay: 0.0
  step_size: null
  gamma: 0.1
  camera_lr_scale: 1.0
  camera_warmup_steps: 0
augment:
  color_prob: 0.5
  brightness: 0.2
  contrast: 0.2
  saturation: 0.2
  hue: 0.1
evaluation:
  min_depth: 1.0e-3
  max_depth: ${model.max_depth}
  median_scaling: [false, true]
  camera_error_size: 256
  # The z80 view: Z-depth of rays within this angle of the axis (range is the headline).
  z_max_angle_deg: 80.0
  # Oracle (GT through the network's clamps and the true lens) and constant rows in every test table.
  reference_rows: true
log_images_every_n_steps: 0
