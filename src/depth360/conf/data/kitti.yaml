# KITTI raw, Eigen split (docs/datasets.md): train/val on `split`, test on `test_split` with its
# exported GT (`python -m depth360.data.kitti export_gt --root <root> --split <test_split>`).
# The split folders are monodepth2's `splits/` (github.com/nianticlabs/monodepth2); by default they
# are looked for under <root>/splits.
_target_: depth360.data.kitti.KittiDataModule
root: ???
split: ${.root}/splits/eigen_zhou       # train_files.txt, val_files.txt
test_split: ${.root}/splits/eigen       # test_files.txt (+ gt_depths.npz)
gt_depths: null                         # default: <test_split>/gt_depths.npz
intrinsics: monodepth2                  # `intrinsics` batch item: monodepth2's K or `calib` (P_rect_0c)
image_ext: auto                         # .png, .jpg (monodepth2's converted frames) or auto
val: true                               # depth validation on val_files.txt (velodyne GT on the fly)
lens_size: [192, 640]                   # (h, w) network input, monodepth2's 640x192
batch_size: 12
eval_batch_size: 8
flip_prob: 0.5
on_error: raise
num_workers: 8
max_val_samples: null
