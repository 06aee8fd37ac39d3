# @package _global_
# The default training data: 8 / 2 / 2 scenes per domain (train / val / test), 128 px lenses.
# sim: 12 scenes x 60 pairs; real: 12 runs x 100 frames at 5 fps; KITTI-style: 4 drives x 20 frames.
name: default
