# The paper's camera exactly: f_cam predicts the axisymmetric model per image, a mirrored training
# sample uses the head's prediction for the mirrored image as it is, one learning rate, no warm-up.
defaults:
  - learned
  - _self_
model: learned
flip_mode: image
