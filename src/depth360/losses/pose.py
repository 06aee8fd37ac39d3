"""J_pose: squared difference between the predicted and the velocity-integrated transform."""

from __future__ import annotations

import torch

from depth360.utils.checks import check_shape


def pose_loss(pred: torch.Tensor, target: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
    """``sum (T_bar_AB - T_AB)^2`` over the matrix entries, mean over the batch.

    Args:
        pred, target: ``(B, 4, 4)`` transforms (the constant last row contributes nothing).
        valid: optional ``(B,)`` bool, samples with a reference transform.
    """
    check_shape("pred", pred, ("B", 4, 4))
    check_shape("target", target, tuple(pred.shape))
    per_sample = (target[:, :3] - pred[:, :3]).square().sum(dim=(1, 2))
    if valid is None:
        return per_sample.mean()
    valid = valid.to(per_sample.dtype)
    return (per_sample * valid).sum() / valid.sum().clamp_min(1)
