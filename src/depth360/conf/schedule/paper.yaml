# @package _global_
# The paper's GS schedule (§IV-A) for any Table I row: 128x128 per lens, batches of 12 real + 12
# simulator images, Adam at 1e-4 without decay, 40 epochs, validation (and the best checkpoint) once
# per epoch.   python train.py +experiment=full schedule=paper trainer=gpu data=gs ...
# (The ladder rungs and the KITTI rows set their own schedules, which take precedence.)
data:
  lens_size: [128, 128]
  batch_size_real: 12
  batch_size_sim: 12
model:
  optim:
    lr: 1.0e-4
    step_size: null
trainer:
  max_epochs: 40
  max_steps: -1
  val_check_interval: 1.0
  check_val_every_n_epoch: 1
report:
  schedule: paper
