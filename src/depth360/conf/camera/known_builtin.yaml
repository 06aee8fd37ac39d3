# The built-in simulator's true lenses (conf/sim/config.yaml: equidistant 190 deg, image circle
# 0.98, off-centre principal points; the values of its camera.json) as a "known" camera.
defaults:
  - known
  - _self_
known:
  front: {family: equidistant, fx: 0.591051199187586, fy: 0.591051199187586, cx: 0.02, cy: -0.015, fov_deg: 190.0, k: []}
  back: {family: equidistant, fx: 0.591051199187586, fy: 0.591051199187586, cx: -0.015, cy: 0.012, fov_deg: 190.0, k: []}
