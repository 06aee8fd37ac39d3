# Depth360 training: `python train.py` trains the full method on the built-in simulator data
# (CPU-sized), then tests and prints the table. Override anything: `python train.py trainer.max_steps=50`.
defaults:
  - data: builtin
  - model: depth360
  - camera: learned_global
  # The camera's own optimiser settings (conf/camera_optim/<camera>.yaml), where it has any.
  - optional camera_optim: ${camera}
  - loss: full
  - trainer: default
  - logger: default
  - callbacks: default
  # The training schedule (steps, image size, batches): cpu (the default) or paper.
  - schedule: cpu
  - paths: default
  - hydra: default
  - _self_

task_name: train
# Global seed (Lightning seeds python, numpy, torch and the data workers).
seed: 0
# Resume: a checkpoint of this run continues it exactly (weights, optimiser, schedulers, loops,
# data order and random draws), e.g. <run>/checkpoints/last.ckpt; `last` = the newest in this run's folder.
ckpt_path: null
# model.rig set and different from the data's dataset.yaml rig: "error" (stop, naming both) or
# "warn" (log both, use model.rig for the model and the data's velocity poses).
rig_mismatch: error
# Keep freed tensor memory in the process (glibc malloc without mmap or trimming): each step reuses the
# previous step's pages instead of page-faulting and zero-filling them again (depth360.utils.memory;
# 1.4-2x faster steps at large batches on CPU, docs/performance.md). false: the C library's defaults.
reuse_freed_memory: true
# Run the test sets after training and print the metric table.
test: true
# Which weights the test uses: "best" (validation monitor) or "last".
test_ckpt: best
# Metric returned to Hydra sweepers (e.g. Optuna); null returns nothing.
optimized_metric: null
# How sweeps/collect.py reports this run (experiments set their Table row and evaluation mode).
report:
  table: null
  row: null
  median_scaled: false
  eval_set: sim
  order: null
  paper: null
  # A labelled variant of the experiment (e.g. the camera of the lens-recovery study: `report.variant=ucm`):
  # the collector gives it a row of its own, `<experiment>[<variant>]`.
  variant: null
