"""Photometric terms of J_bimg: per-pixel reconstruction error and the blended (min) loss.

The per-pixel error is ``ssim_weight * d_ssim + l1_weight * |I - I_hat|`` averaged over colour
channels, with ``d_ssim = clamp((1 - SSIM) / 2, 0, 1)`` from kornia's 3x3 SSIM map. The paper
writes 0.85 on L1 and 0.15 on SSIM while saying it follows monodepth2, which uses 0.85 on SSIM and
0.15 on L1; we follow monodepth2 (NOTES §4) and keep both weights in config. kornia's 3x3 window is
a sampled Gaussian (sigma 1.5), monodepth2's a box: the two differ by a few percent in weighting.
"""

from __future__ import annotations

import kornia
import torch
from kornia.filters import filter2d_separable, get_gaussian_kernel1d

from depth360.utils.checks import check_shape

#: Error given to reconstructions that sample outside the source's valid pixels, so that the
#: per-pixel min picks the other source; pixels with no valid source are excluded.
INVALID_ERROR = 1e4


def photometric_error(
    pred: torch.Tensor, target: torch.Tensor, *, ssim_weight: float = 0.85, l1_weight: float = 0.15
) -> torch.Tensor:
    """Per-pixel photometric error.

    Args:
        pred, target: ``(B, 3, H, W)`` images in [0, 1].

    Returns:
        ``(B, 1, H, W)`` error.
    """
    check_shape("pred", pred, ("B", "C", "H", "W"))
    check_shape("target", target, tuple(pred.shape))
    l1 = (pred - target).abs().mean(1, keepdim=True)
    if ssim_weight == 0:
        return l1_weight * l1
    d_ssim = (
        ((1.0 - kornia.metrics.ssim(pred, target, 3, padding="same")) / 2).clamp(0, 1).mean(1, keepdim=True)
    )
    return ssim_weight * d_ssim + l1_weight * l1


def photometric_errors(
    candidates: torch.Tensor, target: torch.Tensor, *, ssim_weight: float = 0.85, l1_weight: float = 0.15
) -> torch.Tensor:
    """:func:`photometric_error` of K candidate images of one target, computed in one pass.

    Equal to stacking ``photometric_error(candidates[:, k], target)`` over ``k`` (within float rounding:
    the same kornia 3x3 Gaussian window, sigma 1.5, reflect padding, and SSIM constants), but the
    target's local mean and second moment are filtered once rather than K times, and each candidate's
    three filtered maps (mean, second moment, cross moment) go through one separable convolution.
    J_bimg scores six to eight candidates per target lens and scale, so this is most of its cost.

    Args:
        candidates: ``(B, K, 3, H, W)`` images in [0, 1] (reconstructions, identity sources).
        target: ``(B, 3, H, W)``.

    Returns:
        ``(B, K, H, W)`` errors.
    """
    check_shape("candidates", candidates, ("B", "K", "C", "H", "W"))
    b, k, c, h, w = candidates.shape
    check_shape("target", target, (b, c, h, w))
    l1 = (candidates - target.unsqueeze(1)).abs().mean(2)
    if ssim_weight == 0:
        return l1_weight * l1
    kernel = get_gaussian_kernel1d(3, 1.5, device=target.device, dtype=target.dtype)
    y_stats = filter2d_separable(torch.cat([target, target * target], 1), kernel, kernel)
    mu_y, e_yy = y_stats.view(b, 1, 2, c, h, w).unbind(2)
    y = target.unsqueeze(1)
    x_stats = filter2d_separable(
        torch.cat([candidates, candidates * candidates, candidates * y], 2).flatten(0, 1), kernel, kernel
    )
    mu_x, e_xx, e_xy = x_stats.view(b, k, 3, c, h, w).unbind(2)
    c1, c2 = 0.01**2, 0.03**2
    mu_xy = mu_x * mu_y
    mu_xx, mu_yy = mu_x * mu_x, mu_y * mu_y
    num = (2.0 * mu_xy + c1) * (2.0 * (e_xy - mu_xy) + c2)
    den = (mu_xx + mu_yy + c1) * ((e_xx - mu_xx) + (e_yy - mu_yy) + c2)
    ssim = num / (den + 1e-12)
    d_ssim = ((1.0 - ssim) / 2).clamp(0, 1).mean(2)
    return ssim_weight * d_ssim + l1_weight * l1


def masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of ``x`` over ``mask`` (broadcastable, bool); 0 when the mask is empty (keeps the graph)."""
    mask = mask.expand_as(x)
    count = mask.sum()
    return torch.where(mask, x, torch.zeros_like(x)).sum() / count.clamp_min(1)


def min_reprojection_loss(
    errors: torch.Tensor, source_valid: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``f_min``: per-pixel minimum over reconstructions, then the mean over the mask M.

    For J_bimg the reconstructions of a target lens are those from B's front and back lens (the
    blending); without blending only the same lens; in single-camera mode (monodepth2) the source
    frames, optionally with the identity (auto-masking) entries appended by the caller.

    Args:
        errors: ``(B, S, H, W)`` per-pixel errors of S reconstructions of the same target.
        source_valid: ``(B, S, H, W)`` bool, the reconstruction sampled a valid source pixel.
        mask: ``(B, 1, H, W)`` bool, target pixels to score (mask M).

    Returns:
        loss (scalar), the per-pixel minimum ``(B, 1, H, W)`` and the argmin ``(B, 1, H, W)`` (the
        blend choice).
    """
    check_shape("errors", errors, ("B", "S", "H", "W"))
    check_shape("source_valid", source_valid, tuple(errors.shape))
    check_shape("mask", mask, (errors.shape[0], 1, errors.shape[2], errors.shape[3]))
    guarded = torch.where(source_valid, errors, torch.full_like(errors, INVALID_ERROR))
    best, choice = guarded.min(dim=1, keepdim=True)
    scored = mask & source_valid.any(dim=1, keepdim=True)
    return masked_mean(best, scored), best, choice


def identity_errors(
    sources: torch.Tensor, target: torch.Tensor, *, ssim_weight: float = 0.85, l1_weight: float = 0.15
) -> torch.Tensor:
    """Errors of the unwarped sources for monodepth2's auto-masking, with its tie-breaking noise.

    They depend on neither depth nor pose, so one evaluation serves every scale of a step.

    Args:
        sources: ``(B, S, 3, H, W)`` unwarped source images; target: ``(B, 3, H, W)``.

    Returns:
        ``(B, S, H, W)`` errors (+ 1e-5 Gaussian noise, so a static pixel is never tied).
    """
    errors = photometric_errors(sources, target, ssim_weight=ssim_weight, l1_weight=l1_weight)
    return errors + 1e-5 * torch.randn_like(errors)


def blended_image_loss(
    recon: torch.Tensor,
    valid: torch.Tensor,
    target: torch.Tensor,
    scored: torch.Tensor,
    *,
    identity_sources: torch.Tensor | None = None,
    identity: torch.Tensor | None = None,
    ssim_weight: float = 0.85,
    l1_weight: float = 0.15,
) -> tuple[torch.Tensor, torch.Tensor]:
    """J_bimg of one target lens (eq. jbimg): the per-pixel min over its reconstructions, then the mean.

    Args:
        recon: ``(B, R, 3, H, W)`` reconstructions of the target lens (from B's front and back lens
            with blending, the same lens without; every source frame).
        valid: ``(B, R, 1, H, W)`` bool, the reconstruction sampled a valid source pixel.
        target: ``(B, 3, H, W)`` the target lens image.
        scored: ``(B, 1, H, W)`` bool, target pixels to score (mask M and the camera's view).
        identity_sources: ``(B, S, 3, H, W)`` unwarped source images for monodepth2's auto-masking
            (their errors join the min, so pixels that a static scene explains better are ignored);
            None: no auto-masking.
        identity: ``(B, S, H, W)`` the same auto-masking entries already computed by
            :func:`identity_errors` (a multi-scale caller computes them once); exclusive with
            ``identity_sources``.

    Returns:
        The loss (scalar) and the per-pixel choice ``(B, 1, H, W)`` (argmin over reconstructions, then
        the identity entries).
    """
    check_shape("recon", recon, ("B", "R", 3, "H", "W"))
    check_shape("valid", valid, (recon.shape[0], recon.shape[1], 1, recon.shape[3], recon.shape[4]))
    if identity_sources is not None and identity is not None:
        raise ValueError("blended_image_loss: pass identity_sources or identity, not both")
    errors = photometric_errors(recon, target, ssim_weight=ssim_weight, l1_weight=l1_weight)
    src_valid = valid[:, :, 0]
    if identity_sources is not None:
        identity = identity_errors(identity_sources, target, ssim_weight=ssim_weight, l1_weight=l1_weight)
    if identity is not None:
        check_shape("identity", identity, (recon.shape[0], "S", recon.shape[3], recon.shape[4]))
        errors = torch.cat([errors, identity], 1)
        src_valid = torch.cat([src_valid, torch.ones_like(identity, dtype=torch.bool)], 1)
    loss, _, choice = min_reprojection_loss(errors, src_valid, scored)
    return loss, choice
