# Your own data: a GS-style sequence folder (docs/data_layout.md §1) and simulator pairs (§2).
# `python train.py data=gs data.real_root=/path/to/gs data.sim_root=/path/to/simpairs`
defaults:
  - builtin
  - _self_
real_root: ???
sim_root: null
builtin: null
lens_size: [128, 128]
batch_size_real: 12
batch_size_sim: 12
