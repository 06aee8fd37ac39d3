# @package _global_
# The ladder's scenes seen through a different true lens, for the lens-recovery study (docs/lens.md):
# stereographic 180 deg, off-centre principal points. Only the clean `sim` domain's sequences are used
# there (the `real` domain keeps its counts so the data module's layout is unchanged).
defaults:
  - ladder
  - _self_
name: ladder_stereographic
camera:
  front: {family: stereographic, fov_deg: 180.0, circle_radius: 0.98, center: [0.02, -0.015], aspect: 1.0, k: []}
  back: {family: stereographic, fov_deg: 180.0, circle_radius: 0.98, center: [-0.015, 0.012], aspect: 1.0, k: []}
