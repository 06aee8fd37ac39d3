# CPU-sized default schedule; `trainer=gpu`, `trainer=ddp` for more hardware.
# Every key here can be overridden on the command line (Lightning Trainer arguments).
_target_: lightning.pytorch.Trainer
default_root_dir: ${paths.output_dir}
accelerator: auto
strategy: auto
devices: 1
num_nodes: 1
max_steps: 500
max_epochs: -1
val_check_interval: 250
check_val_every_n_epoch: null
limit_train_batches: null
limit_val_batches: null
limit_test_batches: null
log_every_n_steps: 10
precision: 32-true
accumulate_grad_batches: 1
gradient_clip_val: null
deterministic: false
num_sanity_val_steps: 1
fast_dev_run: false
enable_progress_bar: true
