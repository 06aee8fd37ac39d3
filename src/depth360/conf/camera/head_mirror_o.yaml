# The paper's per-image head, with the mirrored sample's o_x mirrored back (camera.flip_mode): the head
# always predicts the lens's own camera, which an off-centre principal point needs (docs/lens.md).
defaults:
  - learned
  - _self_
model: learned
flip_mode: mirror_o
