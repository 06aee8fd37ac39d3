# @package _global_
# The self-supervision ladder (docs/ladder.md): the default's scene generator with many more, shorter
# runs (held-out generalisation needs many rooms more than many frames of each), the clean `sim`
# domain also written as GS-style sequences with poses (every frame: 5 fps, ~4-9 cm between frames)
# and without the floor's mirror reflection (the rung-c `real` domain keeps it: the floor losses
# exist for it), KITTI off.
# sim: 30 train + 2 val + 2 test scenes x 50 frames (pairs and sequences); real: the same counts.
name: ladder
domains:
  sim:
    scenes: {train: 30, val: 2, test: 2}
    frames: 50
    stride: 1
    reflection: 0.0
    write_sequences: true
  real:
    scenes: {train: 30, val: 2, test: 2}
    frames: 50
kitti: {enabled: false}
