# The metric table of a checkpoint on any configured dataset (the module's test loop):
#   python -m depth360.eval ckpt=outputs/train/<run>/checkpoints/last.ckpt data=gs data.real_root=/data/gs
defaults:
  - data: builtin
  - trainer: default
  - paths: default
  - hydra: default
  - _self_

task_name: eval
seed: 0
# The checkpoint (Lightning ModelCheckpoint file of `python train.py`).
ckpt: ???
# Where results.md / results.json go; null: beside the checkpoint.
out: null
# An export of the checkpoint (.onnx in onnxruntime, .pt TorchScript) whose outputs replace the networks'
# predictions (the numbers of the deployed file, e.g. an int8 export); null evaluates the networks.
exported: null
# Intra-op threads of the export's runtime (null: its default).
threads: null
# Use the training run's data config (found beside the checkpoint) instead of the `data` group.
data_from_checkpoint: false
# Overrides of the checkpoint's evaluation settings (null keeps the checkpoint's), e.g.
# evaluation.median_scaling=[true] or evaluation.max_depth=80.
evaluation:
  min_depth: null
  max_depth: null
  median_scaling: null
  camera_error_size: null
  z_max_angle_deg: null
  reference_rows: null
# Overrides of the checkpoint's camera settings that do not change the weights (null keeps them).
camera:
  flip_average_at_eval: null
  lookup: null
