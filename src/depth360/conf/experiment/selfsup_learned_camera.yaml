# @package _global_
# Self-supervision ladder, rung d (docs/ladder.md): depth, pose and the lens, J_bimg + J_sm + J_pose from
# unlabeled video of the clean `sim` domain - rung b with the camera learned instead of known. The
# lens is learned as global parameters of each lens (camera=learned_global); camera=paper_head is the
# paper's per-image head. Reported without median scaling, with the learned lens's ray-angle error.
#   python train.py +experiment=selfsup_learned_camera
defaults:
  - selfsup_learned_pose
  - override /camera: learned_global
  - _self_
task_name: selfsup_learned_camera
model:
  optim:
    # The lens stays at its initial (mid-range, 7.6 deg off) value through the pose warm-up and the
    # first 300 joint steps: until depth has structure, J_bimg's gradient on the lens is noise.
    camera_warmup_steps: 1800
    # A global lens is a few dozen numbers fed by every pixel: a higher rate than the networks'.
    camera_lr_scale: 4.0
trainer:
  # Rung b's 1500 pose warm-up steps, then 1500 joint steps (rung b: 1000): the lens is released at
  # step 1800 with a fresh Adam state (a held camera has no gradient), and from there it takes about
  # 1000 steps to settle - at step 2500 the three seeds were at 0.44, 0.44 and 1.07 degrees, at step
  # 3000 at 0.30, 0.41 and 0.48 (docs/lens.md).
  max_steps: 3000
# Tested with the last weights: the validation monitor (two rooms' depth Abs-Rel) knows nothing of the
# lens, and on seed 1 it picked step 2000, where the lens was still 1.9 degrees off (0.52 at step 2500).
test_ckpt: last
report:
  row: "d: depth + pose + lens (J_bimg + J_sm + J_pose)"
  order: 4
