# The default callbacks, and validation, the best checkpoint and the test on an exponential moving
# average of the weights (Lightning's EMAWeightAveraging) instead of the last step's: in the
# self-supervised ladder the held-out depth moves by 0.05 Abs-Rel between validations 500 steps apart
# (docs/ladder.md), and the average evaluates where training is, not where its last batches pushed it.
# A checkpoint holds the average as its state_dict (what the test, inference and depth360.eval load)
# and the current weights as current_model_state, so a resumed run continues both exactly.
#   python train.py +experiment=selfsup_learned_pose callbacks=ema
defaults:
  - default
  - _self_
weight_averaging:
  _target_: depth360.checkpointing.AveragedWeights
  # About the last 200 steps.
  decay: 0.995
  # From the first joint step: before it the depth network has not trained (pose warm-up).
  update_starting_at_step: ${model.optim.pose_warmup_steps}
