# The built-in simulator data (generated into the cache on first use) through the same loaders
# as user data: GS-style sequences (`real` domain) + simulator pairs (`sim` domain).
_target_: depth360.data.Depth360DataModule
real_root: null
sim_root: null
builtin:
  preset: default
  cache_dir: ${paths.cache_dir}
# Per-lens network input (the stored images are 128 x 128 per lens; the CPU default halves them).
lens_size: [64, 64]
batch_size_real: 4
batch_size_sim: 4
eval_batch_size: 8
train_sources: [real, sim]
n_g: 5
# Source frames per target: random (the paper: one within +-n_g) or both (one before, one after).
source_frames: random
m_r: 5
flip_prob: 0.5
on_error: raise
num_workers: 2
max_eval_samples: null
# Which built-in domain supplies the sequences: real (sensor effects) or sim (clean; preset ladder).
builtin_sequences: real
