"""Geometry: rigid transforms, the camera rig, velocity integration and the robot footprint."""

from depth360.geometry.footprint import (
    floor_z,
    footprint_depth,
    footprint_disc,
    footprint_points,
    footprint_target,
    sparse_depth,
)
from depth360.geometry.rig import CameraRig, robot_frame_points
from depth360.geometry.transforms import (
    invert_transform,
    make_transform,
    pose_from_axis_angle,
    rotation_y,
    transform_points,
)
from depth360.geometry.unicycle import (
    compose_se2,
    integrate_trajectory,
    invert_se2,
    relative_pose,
    se2_to_matrix,
    step_motion,
)

__all__ = [
    "CameraRig",
    "compose_se2",
    "floor_z",
    "footprint_depth",
    "footprint_disc",
    "footprint_points",
    "footprint_target",
    "integrate_trajectory",
    "invert_se2",
    "invert_transform",
    "make_transform",
    "pose_from_axis_angle",
    "relative_pose",
    "robot_frame_points",
    "rotation_y",
    "se2_to_matrix",
    "sparse_depth",
    "step_motion",
    "transform_points",
]
