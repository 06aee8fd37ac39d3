# CPU-sized default schedule; `trainer=gpu`, `trainer=ddp` for more hardware.
_target_: lightning.pytorch.Trainer
default_root_dir: ${paths.output_dir}
accelerator: auto
devices: 1
max_steps: 1200
max_epochs: -1
val_check_interval: 300
check_val_every_n_epoch: null
log_every_n_steps: 10
precision: 32-true
gradient_clip_val: null
deterministic: false
num_sanity_val_steps: 1
enable_progress_bar: true
