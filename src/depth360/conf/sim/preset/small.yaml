# @package _global_
# A quick experiment: the default's scenes at 64 px lenses and fewer frames.
name: small
image: {lens_size: 64, supersample: 2}
domains:
  sim: {frames: 40}
  real: {frames: 60}
kitti: {frames: 16, width: 320, height: 96}
