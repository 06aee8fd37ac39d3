# KITTI odometry (Table III, docs/datasets.md): train on train_files.txt (sequences 00-08), test the
# pose network by ATE over 5-frame snippets of test_files_09.txt / test_files_10.txt (monodepth2's
# `splits/odom`). No validation set (no depth GT); checkpoints keep the last epoch.
_target_: depth360.data.odometry.KittiOdometryDataModule
root: ???
split: ${.root}/splits/odom
test_sequences: [9, 10]
snippet_length: 5
gt_camera: image        # GT poses of image_2/3's camera; `cam0`: camera 0's, as monodepth2 compares
intrinsics: monodepth2
image_ext: .png
lens_size: [192, 640]
batch_size: 12
eval_batch_size: 8
flip_prob: 0.5
on_error: raise
num_workers: 8
max_val_samples: null
