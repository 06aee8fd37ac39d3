"""J_depth: the supervised depth loss of Alhashim & Wonka 2018 (DenseDepth) on simulator GT.

DenseDepth computes its loss on inverse-scaled depth ``y = max_depth / depth``::

    L = 0.1 mean|y - y_hat| + mean(|dx(y - y_hat)| + |dy(y - y_hat)|) + clamp((1 - SSIM(y, y_hat)) / 2, 0, 1)

with the SSIM data range ``max_depth / min_depth``. We use this form on the same inverse depth divided
by that range, ``y = min_depth / depth`` in (0, 1] (SSIM range 1): identical up to the scale of the
L1 and gradient terms, which would otherwise be ~100x the photometric loss and swamp it at the
paper's weight lambda_d = 1. It is restricted to pixels with GT inside the image circle (the paper's
M): each mean is over valid pixels, the gradient term over pixel pairs with both ends valid.
Gradients are forward differences; SSIM is kornia's map (3x3 window here, DenseDepth uses 11x11 on
640x480 images; our lens images are 64-128 px), computed by the photometric terms' one-pass form.
"""

from __future__ import annotations

import torch

from depth360.losses.photometric import masked_mean, ssim_dissimilarity
from depth360.utils.checks import check_shape


def _forward_diff(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    dx = x[..., :, 1:] - x[..., :, :-1]
    dy = x[..., 1:, :] - x[..., :-1, :]
    return dx, dy


def alhashim_depth_loss(
    pred: torch.Tensor,
    target: torch.Tensor,
    valid: torch.Tensor,
    *,
    min_depth: float,
    max_depth: float,
    l1_weight: float = 0.1,
    grad_weight: float = 1.0,
    ssim_weight: float = 1.0,
) -> torch.Tensor:
    """DenseDepth loss on inverse depth normalised to (0, 1].

    Args:
        pred: ``(B, 1, H, W)`` predicted Z-depth (> 0).
        target: ``(B, 1, H, W)`` GT Z-depth.
        valid: ``(B, 1, H, W)`` bool pixels with GT.
        min_depth, max_depth: the depth range; ``y = min_depth / depth`` lies in [min/max, 1].

    Returns:
        scalar loss.
    """
    check_shape("pred", pred, ("B", 1, "H", "W"))
    check_shape("target", target, tuple(pred.shape))
    check_shape("valid", valid, tuple(pred.shape))
    valid = valid & (target > 0)
    y_hat = min_depth / pred.clamp(min_depth, max_depth)
    y = min_depth / target.clamp(min_depth, max_depth)
    # Invalid pixels carry the prediction on both sides so SSIM windows see no artificial edges.
    y = torch.where(valid, y, y_hat.detach())
    diff = y - y_hat
    l_depth = masked_mean(diff.abs(), valid)
    dx, dy = _forward_diff(diff)
    vx = valid[..., :, 1:] & valid[..., :, :-1]
    vy = valid[..., 1:, :] & valid[..., :-1, :]
    l_edges = masked_mean(dx.abs(), vx) + masked_mean(dy.abs(), vy)
    l_ssim = masked_mean(ssim_dissimilarity(y_hat.unsqueeze(1), y)[:, 0], valid)
    return l1_weight * l_depth + grad_weight * l_edges + ssim_weight * l_ssim
