defaults:
  - /schema/optim@optim
  - /schema/augment@augment
  - /schema/evaluation@evaluation
  - _self_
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
# What f_pose reads of each frame: spherical (the two lenses side by side, the paper), front (the front
# lens alone) or panorama (one equirectangular view through the current lens, in which a turn of the
# robot is a horizontal shift; needs a camera that is not predicted from the image).
pose_input: spherical
# The pose net's input resized by this factor (1 = the paper's full resolution).
pose_input_scale: 1.0
# net (f_pose, the paper) or reference (T_AB from the integrated velocities: the ladder's rung a).
pose_source: net
# The networks' convolutions on channels-last (NHWC) tensors: the same values, faster on CPU (oneDNN)
# and GPU (docs/performance.md); false = PyTorch's default NCHW.
channels_last: true
# Activation checkpointing of the pose network (its activations recomputed in backward: the same
# gradients, one more forward pass); with loss.checkpoint=true the low-memory setting
# (docs/performance.md).
checkpoint_pose: false
# Camera rig: null = the dataset's (dataset.yaml `rig`); an override {h_cam, l_cam, back_offset}
# that differs from the data's is an error (train.yaml `rig_mismatch`).
rig: null
camera: ${camera}
loss: ${loss}
# optim, augment and evaluation start from depth360.config's OptimConfig, AugmentConfig and
# EvalConfig (their keys and defaults); only what differs is set here.
evaluation:
  max_depth: ${model.max_depth}
log_images_every_n_steps: 0
