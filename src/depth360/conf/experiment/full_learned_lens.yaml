# @package _global_
# Rung e's recipe (docs/lens.md): the full method - every term of J, real sequences + simulator pairs -
# with the lens learned jointly from the video as a global lens, at the self-supervision ladder's
# setting (schedule=ladder: 128 px per lens, a source on each side, auto-masking, pyramid scales, the
# pose warm-up and the lens hold), for 4000 steps, with the floor terms' camera gradient stopped.
#   python train.py +experiment=full_learned_lens seed=<s>          (about 86 min on 2 CPU cores)
# Why these differ from the paper's form (`+experiment=full`: the per-image head, both floor gradients):
# J_fcl and J_lbl see the rays but not the rasterised floor targets, so their gradient into the camera
# pulls the lens off the truth (4.6 deg / 3.4 deg at 3000 steps); without it the worse lens ends at
# 0.86, 0.86 and 1.18 deg median on seeds 0-2 at 4000 steps (docs/lens.md): the best measured recipe,
# not yet the default (the third seed misses 1 deg). The floor terms still train depth and pose; only
# their camera gradient is cut.
defaults:
  - full
  - override /camera: learned_global
  - override /schedule: ladder
  - _self_
task_name: full_learned_lens
# The validation monitor knows nothing of the lens (as in rung d): test the final weights.
test_ckpt: last
loss:
  fcl_camera_grad: false
  lbl_camera_grad: false
trainer:
  max_steps: 4000
report:
  # Rung e of the self-supervision ladder (docs/ladder.md, docs/lens.md), not a row of Table I.
  table: ladder
  row: "e: the full J, lens learned jointly (floor terms' camera gradient stopped)"
  order: 5
