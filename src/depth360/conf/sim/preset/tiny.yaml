# @package _global_
# Seconds to generate: for tests and smoke runs (32 px lenses, a handful of frames).
name: tiny
image: {lens_size: 32, supersample: 2}
domains:
  sim: {scenes: {train: 2, val: 1, test: 1}, frames: 4, stride: 2}
  real: {scenes: {train: 2, val: 1, test: 1}, frames: 8}
kitti: {drives: {train: 1, val: 1, test: 1}, frames: 4, width: 96, height: 32, lidar: {beams: 16, azimuths: 256}}
