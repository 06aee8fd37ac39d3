# @package _global_
# The self-supervision ladder (docs/ladder.md): the default's scenes, the clean `sim` domain also
# written as GS-style sequences with poses (every frame: 5 fps, ~4-9 cm between frames), KITTI off.
# sim: 12 scenes x 100 frames (pairs and sequences); real: 12 runs x 100 frames.
name: ladder
domains:
  sim: {frames: 100, stride: 1, write_sequences: true}
kitti: {enabled: false}
