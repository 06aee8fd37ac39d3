"""J_sm: monodepth2's edge-aware smoothness of mean-normalised disparity."""

from __future__ import annotations

import torch

from depth360.utils.checks import check_shape


def smoothness_loss(
    disp: torch.Tensor, image: torch.Tensor, mask: torch.Tensor | None = None
) -> torch.Tensor:
    """``mean(|dx d*| exp(-|dx I|) + |dy d*| exp(-|dy I|))`` with ``d* = d / mean(d)``.

    Args:
        disp: ``(B, 1, H, W)`` disparity.
        image: ``(B, 3, H, W)`` the image at the same resolution.
        mask: optional ``(B, 1, H, W)`` bool; only differences between two valid pixels count
            (the black area outside a fisheye's image circle has no edges to follow).
    """
    check_shape("disp", disp, ("B", 1, "H", "W"))
    check_shape("image", image, (disp.shape[0], None, disp.shape[2], disp.shape[3]))
    if mask is None:
        mean = disp.mean(dim=(2, 3), keepdim=True)
    else:
        m = mask.to(disp.dtype)
        mean = (disp * m).sum(dim=(2, 3), keepdim=True) / m.sum(dim=(2, 3), keepdim=True).clamp_min(1)
    d = disp / (mean + 1e-7)
    gdx = (d[..., :, 1:] - d[..., :, :-1]).abs()
    gdy = (d[..., 1:, :] - d[..., :-1, :]).abs()
    gix = (image[..., :, 1:] - image[..., :, :-1]).abs().mean(1, keepdim=True)
    giy = (image[..., 1:, :] - image[..., :-1, :]).abs().mean(1, keepdim=True)
    tx, ty = gdx * torch.exp(-gix), gdy * torch.exp(-giy)
    if mask is None:
        return tx.mean() + ty.mean()
    vx = mask[..., :, 1:] & mask[..., :, :-1]
    vy = mask[..., 1:, :] & mask[..., :-1, :]
    tx = torch.where(vx, tx, torch.zeros_like(tx))
    ty = torch.where(vy, ty, torch.zeros_like(ty))
    return tx.sum() / vx.sum().clamp_min(1) + ty.sum() / vy.sum().clamp_min(1)
