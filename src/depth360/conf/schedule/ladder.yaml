# @package _global_
# The self-supervision ladder's setting (docs/ladder.md, rungs a-d) for any Table I row, e.g. the
# full method with the lens learned jointly (rung e at the ladder's setting, docs/lens.md):
#   python train.py +experiment=full camera=learned_global schedule=ladder test_ckpt=last
# (test_ckpt=last as in rung d: the validation monitor knows nothing of the lens; train.yaml's own
# value wins over a schedule's, so it goes on the command line.)
# The `ladder` preset's 30 rooms per domain, 128 px per lens, batches of 4 real + 4 simulator
# images, one source on each side within N_g = 5, auto-masking and the coarse scales on downsampled
# images (where GT is the clearest minimum of J_bimg), Adam at 5e-4, f_pose on the 360 view at half
# resolution and trained alone on J_pose for its first 1500 steps, the lens held until step 1800 and
# then released at 4x the rate: rung d's schedule, 3000 steps.
data:
  builtin: {preset: ladder}
  lens_size: [128, 128]
  batch_size_real: 4
  batch_size_sim: 4
  n_g: 5
  source_frames: both
model:
  # f_pose reads the 360 view at half resolution, as in rungs b-d.
  pose_input_scale: 0.5
  optim:
    lr: 5.0e-4
    pose_warmup_steps: 1500
    camera_warmup_steps: 1800
    camera_lr_scale: 4.0
loss:
  automask: true
  image_scales: pyramid
trainer:
  max_steps: 3000
  val_check_interval: 500
report:
  schedule: ladder
