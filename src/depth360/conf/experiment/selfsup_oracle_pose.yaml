# @package _global_
# Self-supervision ladder, rung a (docs/ladder.md): depth alone from J_bimg + J_sm on the clean `sim`
# domain's sequences, with the true lens (known camera) and the reference relative pose (integrated
# velocities, exact on the simulator). No simulator GT, no floor terms: if depth emerges here, the
# photometric objective and the warps work. Evaluated median-scaled on held-out scenes.
#   python train.py +experiment=selfsup_oracle_pose
defaults:
  - full
  - override /camera: known_builtin
  - _self_
task_name: selfsup_oracle_pose
data:
  builtin: {preset: ladder}
  builtin_sequences: sim
  train_sources: [real]
  lens_size: [128, 128]
  batch_size_real: 4
  n_g: 5
  # One source before and one after each target (monodepth2's -1/+1 within +-N_g): twice the
  # photometric signal per depth prediction, and the per-pixel min handles occlusions.
  source_frames: both
model:
  pose_source: reference
  # From random init a higher rate than monodepth2's 1e-4 (which fine-tunes ImageNet weights) pays:
  # held-out median-scaled Abs-Rel 0.51 vs 0.63 after 200 steps (docs/ladder.md).
  optim: {lr: 5.0e-4}
loss:
  depth: false
  fcl: false
  lbl: false
  pose: false
  # The setting where GT is the clearest minimum of J_bimg (scripts/jbimg_landscape.py, docs/ladder.md):
  # 128 px, N_g = 5, auto-masking on.
  automask: true
  # Coarse scales compare downsampled images: the same held-out depth at step 500 as monodepth2's
  # upsampling (0.171 vs 0.173 median-scaled Abs-Rel) at 1.3x the training speed.
  image_scales: pyramid
trainer:
  max_steps: 1000
  val_check_interval: 500
callbacks:
  model_checkpoint:
    monitor: val/sim/abs_rel_ms
optimized_metric: test/real/abs_rel_ms
report:
  table: ladder
  row: "a: depth (J_bimg + J_sm), true lens, reference pose"
  median_scaled: true
  eval_set: real
  order: 0
  paper: null
