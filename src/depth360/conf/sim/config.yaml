# depth360.sim: the built-in 360-degree indoor simulator (docs/simulator.md).
# This file holds every key with its base value; a preset (conf/sim/preset/<name>.yaml) overrides
# some of them, the command line overrides both:
#   python -m depth360.sim preset=default out=/tmp/sim domains.real.frames=50
# Keys that are not here are errors.
defaults:
  - _self_
  - preset: default
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

name: base            # the preset's name (each preset sets it)
out: null             # output folder (CLI); ensure_builtin() chooses its own under the cache
seed: 0               # base seed; every scene's seed derives from it (disjoint per domain / split)
workers: auto         # processes, at most the CPU cores ("auto": one below 50 rendered megapixels, else min(cores, jobs))
threads: 1            # torch threads per process
progress: true        # tqdm progress bar

image:
  lens_size: 128      # one lens image is lens_size x lens_size; the spherical image is 2x wider
  supersample: 2      # sub-samples per pixel side (2 = 2x2), box-filtered

camera:               # the true lenses (depth360.cameras.Lens.from_fov), one per side
  front: {family: equidistant, fov_deg: 190.0, circle_radius: 0.98, center: [0.02, -0.015], aspect: 1.0, k: []}
  back: {family: equidistant, fov_deg: 190.0, circle_radius: 0.98, center: [-0.015, 0.012], aspect: 1.0, k: []}

rig: {h_cam: 0.57, l_cam: 0.12, back_offset: [0.0, 0.0, 0.0]}

robot: {base_radius: 0.177, base_height: 0.42, mast_radius: 0.018, mast_top: 0.5}

scene:
  length: [16.0, 24.0]
  width: [11.0, 16.0]
  corridor_width: [1.8, 2.6]
  room_width: [3.2, 6.5]
  ceiling: [2.5, 3.1]
  door_width: [1.0, 1.5]
  furniture_density: 0.12
  light_spacing: [2.2, 3.2]
  p_wide_opening: 0.2
  p_neighbour_door: 0.35
  p_pillars: 0.5
  p_inner_room: 0.5

trajectory:
  fps: 5.0
  v_max: 0.45
  omega_max: 0.9
  accel: 0.6
  ang_accel: 2.0
  robot_radius: 0.2
  clearance: 0.12
  p_pause: 0.01

render:
  sectors: 720        # azimuth sectors of the culling (speed only; the result is exact)

domains:
  sim:                # clean shading, GT depth: depth360-simpairs under <out>/pairs
    scenes: {train: 8, val: 2, test: 2}
    frames: 60        # images per scene
    stride: 2         # keep every stride-th frame of the run (more varied pairs)
    reflection: 0.25
    exposure: 1.6
    contrast: 1.0     # texture contrast multiplier (0 = textureless surfaces)
    depth_format: png16_mm   # or npy_m
    write_sequences: false   # also write GS-style sequences with poses under <out>/gs_sim
  real:               # another palette and lighting, sensor effects: depth360-gs under <out>/gs
    scenes: {train: 8, val: 2, test: 2}
    frames: 100       # frames per run (one run per scene)
    reflection: 0.45
    exposure: 1.5
    contrast: 1.0
    sensor:
      shot_noise: 0.012      # noise std = sqrt(shot^2 * value + read^2)
      read_noise: 0.004
      vignetting: 0.35       # relative fall-off at the image circle
      exposure_jitter: 0.08  # std of the per-frame log exposure (auto-exposure drift)
      white_balance: 0.04    # std of the per-run colour gains
      jpeg_quality: 88       # images are JPEG (0 = PNG)

kitti:                # KITTI-raw-style pinhole + velodyne drives under <out>/kitti
  enabled: true
  date: "2011_09_26"
  drives: {train: 2, val: 1, test: 1}
  frames: 20
  width: 640
  height: 192
  supersample: 1
  domain: real        # palette / lighting / sensor of this domain (no JPEG: KITTI is PNG)
  cam_height: 1.65
  cam_forward: 0.3    # cam0 ahead of the robot base (m)
  baseline: 0.06      # cam2 is this far left of cam0 (m)
  lidar: {beams: 64, azimuths: 1024, fov_up: 2.0, fov_down: -24.8, height: 1.73, behind_cam: 0.27, min_range: 0.9}

hydra:
  output_subdir: null
  run:
    dir: .
