# Export a checkpoint's depth + camera networks for deployment and check them against the eager model:
#   python -m depth360.export ckpt=outputs/train/<run>/checkpoints/last.ckpt format=onnx out=depth360.onnx
defaults:
  - paths: default
  - hydra: default
  - _self_

task_name: export
# The checkpoint (Lightning ModelCheckpoint file of `python train.py`).
ckpt: ???
# torchscript (torch.jit.trace + freeze + optimize_for_inference) or onnx (torch.onnx.export).
format: torchscript
# Output file; null writes <ckpt stem>.pt / .onnx beside the checkpoint (+ <out>.json, the report).
out: null
# Batch size of the exported graph (fixed at export).
batch_size: 1
# The check's input: an image file (spherical, the model's aspect ratio) or null for seeded noise.
sample: null
seed: 0
# Check the export against the eager model; the max abs difference of every output must stay below.
check: true
tolerance: 1.0e-4
# TorchScript: freeze + optimize_for_inference (conv-bn folding, oneDNN fusions).
optimize: true
# ONNX opset.
opset: 18
# Axisymmetric surface lookup in the graph: null keeps the model's (active = searchsorted), or min (the
# paper's formula, the same values); the check compares with the eager model's own lookup.
lookup: null
# Flip-average the camera as the evaluation does (null keeps the checkpoint's camera.flip_average_at_eval;
# the eager reference of the check follows the same setting).
flip_average: null
# Torch / onnxruntime intra-op threads (null: the library default).
threads: null
# int8: onnxruntime static quantization of the convolutions (format=onnx; the camera head and the camera
# model stay float). The float graph is kept beside as <out stem>.fp32.onnx. The activation ranges come
# from `calibration`: frames of the deployment (an image folder, an image or a video).
quantize: null
calibration:
  input: null
  count: 32
  frame_step: 1
# The int8 check against the float model: 95th percentile of the relative depth difference over the
# valid pixels, and the max abs difference of each camera output.
quantize_tolerance:
  depth_p95: 0.05
  camera: 0.01
