# @package _global_
# monodepth2's KITTI schedule, shared by the Table II / III rows (kitti_*.yaml; not a row by
# itself: the rows pick the data and the camera): batch 12 of 640x192 (data config), 20 epochs,
# Adam 1e-4 with a x0.1 step after epoch 15, a single camera, depth range 0.1-100 m, auto-masking,
# no simulator / floor / velocity terms; evaluation capped at 80 m (Eigen protocol). The paper's
# encoders are ImageNet-pretrained: set model.depth_weights / model.pose_weights to local
# torchvision resnet18 .pth files.
model:
  n_lenses: 1
  max_depth: 100.0
  depth_output: z       # monodepth2's Z-depth (a pinhole camera has no rim)
  init_depth: null      # monodepth2's init
  optim: {lr: 1.0e-4, step_size: 15, gamma: 0.1}
  evaluation: {min_depth: 1.0e-3, max_depth: 80.0}
loss:
  automask: true
  depth: false
  fcl: false
  lbl: false
  pose: false
trainer:
  max_epochs: 20
  max_steps: -1
  val_check_interval: 1.0
  check_val_every_n_epoch: 1
callbacks:
  model_checkpoint:
    monitor: val/kitti/abs_rel_ms
