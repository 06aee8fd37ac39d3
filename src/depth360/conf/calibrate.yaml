# Calibrate a dual-fisheye 360 camera from a video (depth360.calibrate):
#   depth360-calibrate input=walk.mp4 velocities=walk.csv out=calib/
#   python -m depth360.calibrate input=[a.mp4,b.mp4] velocities=[a.csv,b.csv] out=calib/ resume=true
defaults:
  - hydra: default
  - _self_

task_name: calibrate
# A video or an image folder of the camera, or a list of them (one sequence each).
input: ???
# Per input, its velocity log: CSV with columns time (s), v (m/s), omega (rad/s, CCW +).
velocities: ???
# Instead of input/velocities: an existing GS-style dataset (docs/data_layout.md) to train on.
dataset: null
# Output folder: data/, train/, camera.json, camera_opencv.yaml, camchain_*.yaml, report.png/html.
out: ???
# side_by_side: front | back fisheye squares side by side (width = 2 x height); theta_s: the raw
# 1280x720 RICOH THETA S live stream (the crops of conf/import_theta/theta_s.yaml).
frame_layout: side_by_side
# Optional spherical mask PNG at the imported size (2 lens_size x lens_size, 255 = valid: e.g. without
# the robot's body), ANDed with the image circles.
mask: null
# Image folders: frame rate or a times file (one time a line); videos use their own time stamps.
fps: null
times: null
# Seconds added to frame times to reach the velocity log's clock.
time_offset: 0.0
# Camera rig of the dataset (camera height above the floor, ahead of the base; metres).
rig: {h_cam: 0.57, l_cam: 0.12, back_offset: [0.0, 0.0, 0.0]}
# Network input per lens (the imported frames are this size).
lens_size: 128
# Schedule: `epochs` passes over the frames at `batch_size` (6.667: rung d's 2500 steps of 4 over the
# ladder's 1500 train frames), within [min_steps, max_steps]; `steps`
# sets the total directly. The pose warm-up and the lens hold are fractions of it (rung d's).
steps: null
epochs: 6.667
min_steps: 1000
max_steps: 20000
batch_size: 4
pose_warmup_fraction: 0.6
camera_warmup_fraction: 0.72
seed: 0
num_workers: 2
checkpoint_every: 50
# Continue an interrupted run from <out>/train/checkpoints/last.ckpt (false: such a run is an error).
resume: true
# Extra train.py overrides, e.g. [trainer=gpu] or [model.optim.camera_lr_scale=2].
train_overrides: []
# Frames predicted for the export and the report.
report_frames: 8
# A camera.json with the true lenses (e.g. the simulator's): the learned lens is scored against it.
true_camera: null
progress: true
