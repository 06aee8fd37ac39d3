# Table II's mixed set (†): KITTI + Cityscapes + folders (the bike set) + the GS front fisheye, each
# fitted to KITTI's 640x192; validation and test on KITTI (docs/datasets.md). Set a root to null
# (or folder_roots to []) to leave that source out.
_target_: depth360.data.mixed.MixedDataModule
kitti_root: ???
split: ${.kitti_root}/splits/eigen_zhou
test_split: ${.kitti_root}/splits/eigen
gt_depths: null
cityscapes_root: ???
cityscapes: {split: train, frame_step: 2, bottom_crop: 0.25, image_size: [1024, 2048]}
folder_roots: ???
folder: {split: train, frame_step: 1}
gs_root: ???             # a depth360-gs dataset (GO Stanford, `python -m depth360.data.import_theta`)
gs: {split: train, frame_step: 1}
cache_dir: ${paths.cache_dir}/folder_frames
kitti_fit: squash        # KITTI as in its own rows (what the test images get)
other_fit: cover         # the paper's centre crop (square pixels kept)
image_ext: auto
val: true
lens_size: [192, 640]
batch_size: 12
eval_batch_size: 8
flip_prob: 0.5
on_error: raise
num_workers: 8
max_val_samples: null
