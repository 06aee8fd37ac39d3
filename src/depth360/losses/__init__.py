"""The terms of the objective J = J_bimg + l_d J_depth + l_f (J_fcl + J_lbl) + l_p J_pose + l_s J_sm.

One function per term; :mod:`depth360.module` combines them with the weights from config.
"""

from depth360.losses.depth import alhashim_depth_loss
from depth360.losses.floor import footprint_consistency_loss, lower_boundary_loss
from depth360.losses.photometric import (
    INVALID_ERROR,
    ImageLoss,
    blended_image_loss,
    checkpointed_image_loss,
    downsample_images,
    gaussian_blur3,
    identity_entries,
    identity_errors,
    image_loss,
    masked_mean,
    min_reprojection_loss,
    photometric_error,
    photometric_errors,
    pyramid_level,
    reconstructions,
    ssim_dissimilarity,
)
from depth360.losses.pose import pose_loss
from depth360.losses.smoothness import smoothness_loss

__all__ = [
    "INVALID_ERROR",
    "ImageLoss",
    "alhashim_depth_loss",
    "blended_image_loss",
    "checkpointed_image_loss",
    "downsample_images",
    "identity_entries",
    "footprint_consistency_loss",
    "gaussian_blur3",
    "identity_errors",
    "image_loss",
    "lower_boundary_loss",
    "masked_mean",
    "min_reprojection_loss",
    "photometric_error",
    "photometric_errors",
    "pose_loss",
    "pyramid_level",
    "reconstructions",
    "smoothness_loss",
    "ssim_dissimilarity",
]
