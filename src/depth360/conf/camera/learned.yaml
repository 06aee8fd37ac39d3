# The paper's learnable axisymmetric camera, predicted per image by f_cam.
model: learned
n_segments: 32
r_range: [0.5, 1.5]
o_range: 1.0
slope_scale: null
min_width: 0.02
lookup: active
known: null
pinhole: null
flip_average_at_eval: true
