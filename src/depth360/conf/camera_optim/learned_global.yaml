# @package model.optim
# How a global lens trains (selected with the camera: train.yaml's `optional camera_optim: ${camera}`).
# Its few dozen numbers are fed by every pixel of every image, so they take a higher rate than the
# networks (20 x 1e-4 = 2e-3, the rate rung d of the ladder converges at), and they wait out the first
# steps, while depth is still noise and J_bimg's gradient on the lens is noise too. Experiments that set
# these keys themselves (the ladder, calibration, the lens-recovery sweep) win over this file.
camera_lr_scale: 20.0
camera_warmup_steps: 100
