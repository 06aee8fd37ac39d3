"""J_floor = J_fcl + J_lbl: the floor losses (paper §III-C).

* J_fcl (footprint consistency, eq. foc): L1 between the predicted depth and the sparse GT depth
  ``D_bar`` rasterised from the robot's footprints within +-M_r steps (eq. dabar), over the pixels
  with a GT value (``M_f``), per lens.
* J_lbl (lower boundary, eq. flc): ``mean(max(0, Y - h_cam))`` over the back-projected points of each
  lens (camera frame, y down), so nothing is predicted below the floor.
"""

from __future__ import annotations

import torch

from depth360.losses.photometric import masked_mean
from depth360.utils.checks import check_shape


def footprint_consistency_loss(pred: torch.Tensor, gt: torch.Tensor, gt_mask: torch.Tensor) -> torch.Tensor:
    """J_fcl for one lens.

    Args:
        pred: ``(B, 1, H, W)`` predicted Z-depth.
        gt: ``(B, 1, H, W)`` sparse footprint depth ``D_bar``.
        gt_mask: ``(B, 1, H, W)`` bool ``M_f`` (and the image mask M).

    Returns:
        scalar: mean absolute error over the ``N_m`` GT pixels (0 if there are none).
    """
    check_shape("pred", pred, ("B", 1, "H", "W"))
    check_shape("gt", gt, tuple(pred.shape))
    check_shape("gt_mask", gt_mask, tuple(pred.shape))
    return masked_mean((gt - pred).abs(), gt_mask)


def lower_boundary_loss(points: torch.Tensor, valid: torch.Tensor, h_cam: float) -> torch.Tensor:
    """J_lbl for one lens.

    Args:
        points: ``(B, 3, H, W)`` back-projected points in the lens frame (y down).
        valid: ``(B, 1, H, W)`` bool pixels to use (mask M and in view).
        h_cam: camera height above the floor in metres.

    Returns:
        scalar ``mean(max(0, Y - h_cam))`` over the valid points.
    """
    check_shape("points", points, ("B", 3, "H", "W"))
    check_shape("valid", valid, (points.shape[0], 1, points.shape[2], points.shape[3]))
    below = torch.relu(points[:, 1:2] - h_cam)
    return masked_mean(below, valid)
