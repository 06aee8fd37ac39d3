"""``depth360.sim``: the built-in 360-degree indoor simulator (docs/simulator.md).

It renders teleoperated robot runs through a dual-fisheye camera in procedural 2.5D indoor floors,
with every ground truth (true lens, Z-depth, poses, floor masks), in the layouts of
``docs/data_layout.md``. Entry points:

* :func:`ensure_builtin` -- the preset's dataset, generated into the cache once;
* ``python -m depth360.sim preset=default out=<dir>`` -- the same from the command line;
* the lower-level pieces: :func:`generate_scene`, :func:`plan_run`, :func:`rig_rays`,
  :class:`FisheyeRenderer`, :class:`PinholeRenderer`, :func:`lidar_scan`, :mod:`depth360.sim.writers`.
"""

from depth360.sim.config import compose, config_hash, presets, spec_from_config
from depth360.sim.generate import (
    BuiltinPaths,
    builtin_root,
    ensure_builtin,
    generate,
    load_run,
    run_job,
    scene_seed,
)
from depth360.sim.kitti import KittiRig, PinholeRenderer, lidar_scan, read_calib_file
from depth360.sim.materials import Palette, noise_tile
from depth360.sim.render import FisheyeRenderer, Frame, Shading
from depth360.sim.robot import RigRays, RobotBody, rig_rays
from depth360.sim.scene import Scene, SceneConfig, generate_scene
from depth360.sim.sensor import Sensor, SensorRun
from depth360.sim.trace import build_sectors, trace
from depth360.sim.trajectory import Run, TrajectoryConfig, integrate_commands, plan_run

__all__ = [
    "BuiltinPaths",
    "FisheyeRenderer",
    "Frame",
    "KittiRig",
    "Palette",
    "PinholeRenderer",
    "RigRays",
    "RobotBody",
    "Run",
    "Scene",
    "SceneConfig",
    "Sensor",
    "SensorRun",
    "Shading",
    "TrajectoryConfig",
    "build_sectors",
    "builtin_root",
    "compose",
    "config_hash",
    "ensure_builtin",
    "generate",
    "generate_scene",
    "integrate_commands",
    "lidar_scan",
    "load_run",
    "noise_tile",
    "plan_run",
    "presets",
    "read_calib_file",
    "rig_rays",
    "run_job",
    "scene_seed",
    "spec_from_config",
    "trace",
]
