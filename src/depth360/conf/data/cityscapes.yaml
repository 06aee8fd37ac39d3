# Cityscapes leftImg8bit_sequence (+ camera/*.json), training only (docs/datasets.md).
_target_: depth360.data.cityscapes.CityscapesDataModule
root: ???
split: train
frame_step: 2            # every other frame (SfMLearner: 17 Hz is close to KITTI's 10 Hz then)
bottom_crop: 0.25        # cut the ego car's bonnet and logo off the bottom
image_size: [1024, 2048] # stored (H, W)
fit: cover               # centre crop to the input's aspect ratio, then resize
intrinsics: true         # read camera/*.json (the `intrinsics` batch item)
lens_size: [192, 640]
batch_size: 12
eval_batch_size: 8
flip_prob: 0.5
on_error: raise
num_workers: 8
max_val_samples: null
