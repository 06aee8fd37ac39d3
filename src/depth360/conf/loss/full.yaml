# J = J_bimg + l_d J_depth + l_f (J_fcl + J_lbl) + l_p J_pose + l_s J_sm: the paper's weights and every
# term on. Every key and its default is depth360.config.LossConfig (the schema); print the composed
# values with `python train.py --cfg job --package loss`. The paper writes 0.85 on L1 / 0.15 on SSIM
# but follows monodepth2, which puts 0.85 on SSIM (docs/design.md).
defaults:
  - /schema/loss@_here_
  - _self_
