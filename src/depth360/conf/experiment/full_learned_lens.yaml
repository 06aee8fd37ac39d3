# @package _global_
# Rung e's recipe (docs/lens.md): the full method - every term of J, real sequences + simulator pairs -
# with the lens learned jointly from the video as a global lens, at the self-supervision ladder's
# setting (schedule=ladder: 128 px per lens, a source on each side, auto-masking, pyramid scales, the
# pose warm-up and the lens hold), for 4000 steps, with the floor terms' camera gradient stopped and
# every learning rate annealed (half cosine) to 0 over the last 1000 steps.
#   python train.py +experiment=full_learned_lens seed=<s>          (about 86 min on 2 CPU cores)
# Why these differ from the paper's form (`+experiment=full`: the per-image head, both floor gradients):
# J_fcl and J_lbl see the rays but not the rasterised floor targets, so their gradient into the camera
# pulls the lens off the truth (4.6 deg / 3.4 deg at 3000 steps); without it the worse lens ends at
# 0.86, 0.86 and 1.18 deg median on seeds 0-2 at 4000 steps at a constant rate (docs/lens.md). At a
# constant rate the lens wanders a few tenths of a degree around its optimum instead of settling; with
# the rates annealed over steps 3000-4000 seeds 0 and 2 end at 0.93 / 0.88 and 0.76 / 0.62 deg (from
# 0.86 / 0.84 and 1.18 / 1.12) and the depth improves on both; seed 1 is not measured yet. The floor
# terms still train depth and pose; only their camera gradient is cut.
defaults:
  - full
  - override /camera: learned_global
  - override /schedule: ladder
  - _self_
task_name: full_learned_lens
# The validation monitor knows nothing of the lens (as in rung d): test the final weights.
test_ckpt: last
model:
  optim:
    # The anneal ends with the run: trainer.max_steps=6000 anneals over steps 3000-6000.
    decay_steps: [3000, "${trainer.max_steps}"]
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
