# @package _global_
# More of everything for longer runs: 16 / 4 / 4 scenes per domain, longer runs.
name: large
domains:
  sim: {scenes: {train: 16, val: 4, test: 4}, frames: 150}
  real: {scenes: {train: 16, val: 4, test: 4}, frames: 200}
kitti: {drives: {train: 4, val: 1, test: 1}, frames: 60}
