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
# DataLoader workers. 0: the built-in data load in the training process. On 2 cores, workers take CPU
# time from the two torch threads and a descheduled OpenMP thread stalls every parallel region: rung b
# took 18 min 15 s with 0 workers against 34 min 23 s with 2, and the default job's step 0.40 s vs 0.48 s
# (docs/performance.md). The samples' random draws do not depend on it (data/resumable.py). Set 2-8 on
# machines with cores to spare.
num_workers: 0
max_eval_samples: null
# Which built-in domain supplies the sequences: real (sensor effects) or sim (clean; preset ladder).
builtin_sequences: real
