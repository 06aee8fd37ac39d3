_target_: depth360.module.Depth360Module
lens_size: ${data.lens_size}
n_lenses: 2
num_layers: 18
# Local torchvision ResNet weights (.pth); null = random init. Nothing is ever downloaded.
depth_weights: null
pose_weights: null
min_depth: 0.1
max_depth: 20.0
pose_input: spherical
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
log_images_every_n_steps: 0
