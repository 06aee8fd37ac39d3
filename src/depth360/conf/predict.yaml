# Depth maps, 360-degree point clouds and the learned camera of a checkpoint:
#   python -m depth360.predict ckpt=outputs/train/<run>/checkpoints/last.ckpt input=frames/ out=pred/
defaults:
  - paths: default
  - hydra: default
  - _self_

task_name: predict
# The checkpoint (Lightning ModelCheckpoint file of `python train.py`).
ckpt: ???
# An image, a folder of images or a video (spherical front | back frames of the model's aspect ratio).
input: ???
# Output folder (depth/, mask/, vis/, points/, camera.json, camera_opencv.yaml, summary.json).
out: ???
# Mask M (spherical 8-bit PNG, 255 = valid); null: the mask.png of the checkpoint's training data.
mask: null
# Frames per forward pass.
batch_size: 8
device: cpu
# Channels-last (NHWC) convolutions: the same values (to float32 rounding), several times faster on CPU.
channels_last: true
# Torch intra-op threads (null: the library default).
threads: null
# Videos and folders: every n-th frame, and at most this many (null: all).
frame_step: 1
max_frames: null
# A frame that cannot be read (folders, videos): skip (reported, counted) or raise.
on_error: skip
# What to write per frame, at the input's resolution: depth/<name>.npy (Z, metres), depth/<name>.png
# (colour of log range) and vis/<name>.png (input | depth), mask/<name>.png (255 = a prediction),
# points/<name>.ply; `camera` writes the run's mean camera once; `video` (video input) depth.mp4 of the
# input | depth frames; `rerun` recording.rrd (pip install 'depth360[viz]').
write:
  npy: true
  png: true
  mask: true
  ply: true
  camera: true
  # camchain_<model>.yaml: Kalibr camchains of models fitted to a learned axisymmetric lens.
  kalibr: true
  video: true
  rerun: false
# Colour images: log range between these percentiles of each image (near bright).
colour_percentiles: [2.0, 98.0]
# NaN in the depth .npy outside the mask and the camera model's view.
nan_invalid: true
# Point clouds: binary (little endian) or ascii, every n-th pixel, drop points beyond (metres, null: none).
ply_format: binary
ply_stride: 1
max_depth: null
# OpenCV export size (H, W) of one lens image in pixels; null: the input's lens images.
camera_image_size: null
# Overrides of the checkpoint's camera settings that do not change the weights (null keeps them).
camera:
  flip_average_at_eval: null
  lookup: null
# tqdm progress bar for folders and videos.
progress: true
