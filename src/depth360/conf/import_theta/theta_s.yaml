# python -m depth360.data.import_theta input=<video | image folder> velocities=<csv> out=<dir>
# RICOH THETA S live stream (1280x720 dual fisheye) -> GS-style dataset (docs/data_layout.md §1).
defaults:
  - import_theta_schema
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

input: ???               # a video (.mp4, .avi, ...) or a folder of frames
velocities: ???          # CSV with its own time stamps: time (s), v (m/s), omega (rad/s, CCW +)
out: ???                 # dataset root (created, or an existing depth360-gs dataset to add to)
name: null               # sequence name (default: the input's name); `<name>_<k>` if the log has gaps
split: train             # appended to splits/<split>.txt
times: null              # image folders: file of frame times (s), one a line (last CSV field)
fps: null                # image folders: frame rate instead of a times file
start_time: 0.0          # image folders with fps: time of the first frame
time_source: auto        # videos: msec (CAP_PROP_POS_MSEC), fps, auto (msec unless it stays 0)
time_offset: 0.0         # seconds added to frame times to reach the velocity log's clock
velocity_columns: {time: time, v: v, omega: omega}
max_gap: 0.5             # frames inside a log gap longer than this (s) are dropped
min_frames: 2            # shorter runs of kept frames are dropped
frame_size: [1280, 720]  # W, H of the raw frames (an other size is an error)
radius: 280              # image-circle radius (px)
front: {center: [310, 321], transpose: true, flip: 1}   # flip: cv2.flip code, 1 = about the vertical axis
back: {center: [971, 321], transpose: true, flip: 0}    # 0 = about the horizontal axis
lens_size: 128           # output per lens (the image is 2 * lens_size wide)
mask_margin: 0.0         # shrink the image circles of mask.png by this many raw pixels
robot_mask: null         # optional 256x128 PNG (255 = valid, e.g. without the robot) ANDed in
image_ext: .png
rig: {h_cam: 0.57, l_cam: 0.12, back_offset: [0.0, 0.0, 0.0]}
overwrite: false
progress: true

hydra:
  output_subdir: null
  run:
    dir: .
