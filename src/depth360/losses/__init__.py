"""The terms of the objective J = J_bimg + l_d J_depth + l_f (J_fcl + J_lbl) + l_p J_pose + l_s J_sm.

One function per term; :mod:`depth360.module` combines them with the weights from config.
"""

from depth360.losses.depth import alhashim_depth_loss
from depth360.losses.floor import footprint_consistency_loss, lower_boundary_loss
from depth360.losses.photometric import (
    INVALID_ERROR,
    ImageLoss,
    blended_image_loss,
    image_loss,
    masked_mean,
    min_reprojection_loss,
    photometric_error,
    reconstructions,
)
from depth360.losses.pose import pose_loss
from depth360.losses.smoothness import smoothness_loss

__all__ = [
    "INVALID_ERROR",
    "ImageLoss",
    "alhashim_depth_loss",
    "blended_image_loss",
    "footprint_consistency_loss",
    "image_loss",
    "lower_boundary_loss",
    "masked_mean",
    "min_reprojection_loss",
    "photometric_error",
    "pose_loss",
    "reconstructions",
    "smoothness_loss",
]
