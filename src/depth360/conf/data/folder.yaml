# A folder of videos / image sequences of one camera each (the bike set, your own pinhole videos),
# training only, learned camera (docs/datasets.md). Videos are decoded once into cache_dir.
_target_: depth360.data.folder.FolderDataModule
root: ???
cache_dir: ${paths.cache_dir}/folder_frames
split: train             # splits/train.txt selects sequences when present
frame_step: 1
fit: cover
lens_size: [192, 640]
batch_size: 12
eval_batch_size: 8
flip_prob: 0.5
on_error: raise
num_workers: 8
max_val_samples: null
