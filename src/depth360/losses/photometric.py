"""Photometric terms of J_bimg: per-pixel reconstruction error and the blended (min) loss.

The per-pixel error is ``ssim_weight * d_ssim + l1_weight * |I - I_hat|`` averaged over colour
channels, with ``d_ssim = clamp((1 - SSIM) / 2, 0, 1)`` from kornia's 3x3 SSIM map. The paper
writes 0.85 on L1 and 0.15 on SSIM while saying it follows monodepth2, which uses 0.85 on SSIM and
0.15 on L1; we follow monodepth2 (docs/design.md §4) and keep both weights in config. kornia's 3x3 window is
a sampled Gaussian (sigma 1.5), monodepth2's a box: the two differ by a few percent in weighting.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import kornia
import torch
import torch.nn.functional as F
from kornia.filters import get_gaussian_kernel1d

from depth360.geometry.transforms import invert_transform, transform_points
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


#: kornia's 3-tap Gaussian (sigma 1.5) of its 3x3 SSIM window, outer taps and centre.
_G_OUTER, _G_CENTRE = get_gaussian_kernel1d(3, 1.5, dtype=torch.float64)[0, :2].tolist()


def gaussian_blur3(x: torch.Tensor) -> torch.Tensor:
    """kornia's 3x3 SSIM window (separable Gaussian, sigma 1.5, reflect padding) as shifted sums.

    Equal to ``kornia.filters.filter2d_separable(x, k, k)`` with ``k = get_gaussian_kernel1d(3, 1.5)``
    within float rounding. A depthwise convolution with a 3-tap kernel is a poor fit for oneDNN on CPU:
    forward + backward, the shifted sums are 1.3x (640x192) to 6x (one channel, 128 px) faster, and
    their backward keeps no input alive (docs/performance.md).

    Args:
        x: ``(B, C, H, W)`` with ``H, W >= 2``.

    Returns:
        ``(B, C, H, W)``.
    """
    check_shape("x", x, ("B", "C", "H", "W"))
    p = F.pad(x, (1, 1, 1, 1), mode="reflect")
    rows = _G_OUTER * (p[..., :-2] + p[..., 2:]) + _G_CENTRE * p[..., 1:-1]
    return _G_OUTER * (rows[..., :-2, :] + rows[..., 2:, :]) + _G_CENTRE * rows[..., 1:-1, :]


def ssim_dissimilarity(candidates: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """``clamp((1 - SSIM) / 2, 0, 1)`` of K candidates against one target, per channel, in one pass.

    kornia's SSIM map (``kornia.metrics.ssim(candidate, target, 3, padding="same")``: the 3x3 Gaussian
    window of :func:`gaussian_blur3`, constants for images in [0, 1]), but the target's local mean and
    second moment are filtered once rather than K times, and each candidate's three maps (mean, second
    moment, cross moment) in one filter pass.

    Args:
        candidates: ``(B, K, C, H, W)``.
        target: ``(B, C, H, W)``.

    Returns:
        ``(B, K, C, H, W)``.
    """
    check_shape("candidates", candidates, ("B", "K", "C", "H", "W"))
    b, k, c, h, w = candidates.shape
    check_shape("target", target, (b, c, h, w))
    mu_y, e_yy = gaussian_blur3(torch.cat([target, target * target], 1)).view(b, 1, 2, c, h, w).unbind(2)
    y = target.unsqueeze(1)
    x_maps = torch.cat([candidates, candidates * candidates, candidates * y], 2)
    x_stats = gaussian_blur3(x_maps.flatten(0, 1))
    mu_x, e_xx, e_xy = x_stats.view(b, k, 3, c, h, w).unbind(2)
    c1, c2 = 0.01**2, 0.03**2
    mu_xy = mu_x * mu_y
    mu_xx, mu_yy = mu_x * mu_x, mu_y * mu_y
    num = (2.0 * mu_xy + c1) * (2.0 * (e_xy - mu_xy) + c2)
    den = (mu_xx + mu_yy + c1) * ((e_xx - mu_xx) + (e_yy - mu_yy) + c2)
    return ((1.0 - num / (den + 1e-12)) / 2).clamp(0, 1)


def photometric_errors(
    candidates: torch.Tensor, target: torch.Tensor, *, ssim_weight: float = 0.85, l1_weight: float = 0.15
) -> torch.Tensor:
    """:func:`photometric_error` of K candidate images of one target, computed in one pass.

    Equal to stacking ``photometric_error(candidates[:, k], target)`` over ``k`` (within float rounding),
    through :func:`ssim_dissimilarity`. J_bimg scores six to eight candidates per target lens and scale,
    so this is most of its cost.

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
    d_ssim = ssim_dissimilarity(candidates, target).mean(2)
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


def downsample_images(
    size: tuple[int, int], target: torch.Tensor, sources: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """J_bimg's images at a coarser scale (``loss.image_scales=pyramid``), area-downsampled.

    Args:
        size: ``(h_s, w_s)``; target ``(B, L, 3, h, w)``, sources ``(B, S, L, 3, h, w)``, mask
            ``(B, L, 1, h, w)`` bool.

    Returns:
        The three at ``(h_s, w_s)``; a coarse pixel is in the mask when all its fine pixels are.
    """

    def down(x: torch.Tensor) -> torch.Tensor:
        return F.interpolate(x.flatten(0, -4), size, mode="area").view(*x.shape[:-2], *size)

    return down(target), down(sources), down(mask.to(target.dtype)) > 0.999


def identity_entries(
    target: torch.Tensor, sources: torch.Tensor, *, automask: bool, ssim_weight: float, l1_weight: float
) -> list[torch.Tensor | None]:
    """Per lens of ``target (B, L, 3, h, w)``, the :func:`identity_errors` of ``sources
    (B, S, L, 3, h, w)`` for auto-masking; None for every lens without it."""
    w = {"ssim_weight": ssim_weight, "l1_weight": l1_weight}
    return [
        identity_errors(sources[:, :, a], target[:, a], **w) if automask else None
        for a in range(target.shape[1])
    ]


def pyramid_level(
    depth: torch.Tensor,
    cameras: Sequence,
    target: torch.Tensor,
    sources: torch.Tensor,
    mask: torch.Tensor,
    *,
    range_output: bool,
    automask: bool,
    ssim_weight: float = 0.85,
    l1_weight: float = 0.15,
) -> tuple:
    """J_bimg's inputs at a coarser scale's own resolution (``loss.image_scales=pyramid``).

    Args:
        depth: ``(B, L, 1, h_s, w_s)`` the scale's depth, range (``range_output``) or Z.
        cameras: per lens, its camera; target ``(B, L, 3, h, w)``, sources ``(B, S, L, 3, h, w)``,
            mask ``(B, L, 1, h, w)`` at the lens size.

    Returns:
        per lens the points ``(B, 3, h_s, w_s)``, the images and mask downsampled to ``(h_s, w_s)``
        (:func:`downsample_images`), per lens the scored pixels and the auto-masking entries: the
        arguments of :func:`image_loss` at this scale.
    """
    size = tuple(depth.shape[-2:])
    target, sources, mask = downsample_images(size, target, sources, mask)
    points, scored = [], []
    for a, camera in enumerate(cameras):
        rays, valid = camera.rays(*size)
        z = depth[:, a] / torch.linalg.vector_norm(rays, dim=1, keepdim=True) if range_output else depth[:, a]
        points.append(rays * z)
        scored.append(valid & mask[:, a])
    identity = identity_entries(
        target, sources, automask=automask, ssim_weight=ssim_weight, l1_weight=l1_weight
    )
    return points, target, sources, mask, scored, identity


def reconstructions(
    points: Sequence[torch.Tensor],
    cameras: Sequence,
    T_AB: torch.Tensor,
    sources: torch.Tensor,
    source_mask: torch.Tensor,
    lens_transforms: Sequence[torch.Tensor],
    source_lenses: Sequence[Sequence[int]],
) -> tuple[torch.Tensor, torch.Tensor]:
    """The reconstructions I_hat^{B^beta}_{A^alpha} of every target lens (eq. trans):
    Q^{B^beta}_{A^alpha} = T_beta T_AB T_alpha^-1 Q_{A^alpha}, projected by lens beta's camera and
    sampled from I_{B^beta}.

    Args:
        points: per target lens alpha, ``(B, 3, h, w)`` points Q_{A^alpha} in lens alpha's frame.
        cameras: per lens, its camera (the camera of lens beta projects into I_{B^beta}).
        T_AB: ``(B, S, 4, 4)`` A^f -> B^f for each source frame.
        sources: ``(B, S, L, 3, h, w)`` source images.
        source_mask: ``(B, L, 1, h, w)`` bool mask M of each lens (valid source pixels).
        lens_transforms: per lens, ``(4, 4)`` front lens frame -> that lens's frame (T_alpha).
        source_lenses: per target lens, the lenses of B that reconstruct it.

    Returns:
        recon ``(B, L, R, 3, h, w)`` and valid ``(B, L, R, 1, h, w)`` with R = S x (number of
        source lenses), ordered source-frame-major.
    """
    recon, valid = [], []
    n_src = sources.shape[1]
    for alpha, q in enumerate(points):
        T_alpha_inv = invert_transform(lens_transforms[alpha].unsqueeze(0))[0]
        rec_a, val_a = [], []
        for s in range(n_src):
            for beta in source_lenses[alpha]:
                T = lens_transforms[beta] @ T_AB[:, s] @ T_alpha_inv  # (B, 4, 4)
                grid, in_view = cameras[beta].project(transform_points(T, q))
                img = F.grid_sample(sources[:, s, beta], grid, padding_mode="border", align_corners=False)
                src_ok = F.grid_sample(
                    source_mask[:, beta].to(img.dtype), grid, mode="nearest", align_corners=False
                )
                rec_a.append(img)
                val_a.append(in_view & (src_ok > 0.5))
        recon.append(torch.stack(rec_a, 1))
        valid.append(torch.stack(val_a, 1))
    return torch.stack(recon, 1), torch.stack(valid, 1)


@dataclass
class ImageLoss:
    """J_bimg at one scale: the loss of each target lens, the reconstructions and the blend choices."""

    #: per target lens, its J_bimg (eq. jbimg) at this scale
    per_lens: list[torch.Tensor]
    #: ``(B, L, R, 3, h, w)`` reconstructions and ``(B, L, R, 1, h, w)`` their validity
    recon: torch.Tensor
    valid: torch.Tensor
    #: per target lens, the per-pixel choice ``(B, 1, h, w)`` (see :func:`blended_image_loss`)
    choices: list[torch.Tensor]


def image_loss(
    points: Sequence[torch.Tensor],
    cameras: Sequence,
    T_AB: torch.Tensor,
    sources: torch.Tensor,
    target: torch.Tensor,
    mask: torch.Tensor,
    scored: Sequence[torch.Tensor],
    *,
    lens_transforms: Sequence[torch.Tensor],
    source_lenses: Sequence[Sequence[int]],
    automask: bool = False,
    identity: Sequence[torch.Tensor | None] | None = None,
    ssim_weight: float = 0.85,
    l1_weight: float = 0.15,
) -> ImageLoss:
    """J_bimg at one scale: the reconstructions of every target lens from the sources (eq. trans,
    :func:`reconstructions`), then each lens's blended loss (:func:`blended_image_loss`), with the
    unwarped sources as auto-masking's identity entries when ``automask``.

    Args:
        points: per target lens, ``(B, 3, h, w)`` points Q_{A^alpha} (f_backproj of this scale's depth).
        cameras: per lens, its camera.
        T_AB: ``(B, S, 4, 4)`` A^f -> B^f for each source frame.
        sources: ``(B, S, L, 3, h, w)`` source images; target ``(B, L, 3, h, w)``.
        mask: ``(B, L, 1, h, w)`` bool mask M (valid source pixels).
        scored: per target lens, ``(B, 1, h, w)`` bool pixels to score (M and the camera's view).
        lens_transforms, source_lenses: see :func:`reconstructions`.
        identity: per target lens, its auto-masking entries already computed by
            :func:`identity_errors` (they depend on neither depth nor pose, so a multi-scale caller
            computes them once per step); None with ``automask``: computed here.
    """
    recon, valid = reconstructions(points, cameras, T_AB, sources, mask, lens_transforms, source_lenses)
    if identity is None:
        identity = identity_entries(
            target, sources, automask=automask, ssim_weight=ssim_weight, l1_weight=l1_weight
        )
    per_lens, choices = [], []
    for a in range(len(points)):
        loss_a, choice = blended_image_loss(
            recon[:, a],
            valid[:, a],
            target[:, a],
            scored[a],
            identity=identity[a],
            ssim_weight=ssim_weight,
            l1_weight=l1_weight,
        )
        per_lens.append(loss_a)
        choices.append(choice)
    return ImageLoss(per_lens, recon, valid, choices)


def checkpointed_image_loss(
    points: Sequence[torch.Tensor],
    cameras: Sequence,
    T_AB: torch.Tensor,
    sources: torch.Tensor,
    target: torch.Tensor,
    mask: torch.Tensor,
    scored: Sequence[torch.Tensor],
    **kwargs,
) -> ImageLoss:
    """:func:`image_loss` under activation checkpointing (``loss.checkpoint``): the same values and
    gradients, but the scale's reconstructions, SSIM maps and error stacks are recomputed in the
    backward pass instead of being kept, so only one scale's worth of them is ever alive (the
    multi-scale J_bimg otherwise keeps all of them until backward). The auto-masking entries must be
    passed precomputed (``identity``): their tie-breaking noise is drawn once, outside.
    """
    from torch.utils.checkpoint import checkpoint

    if kwargs.get("automask") and kwargs.get("identity") is None:
        raise ValueError("checkpointed_image_loss: pass the auto-masking entries as identity=")
    n = len(points)

    def run(*tensors: torch.Tensor) -> tuple[torch.Tensor, ...]:
        out = image_loss(list(tensors[:n]), cameras, tensors[n], sources, target, mask, scored, **kwargs)
        return (*out.per_lens, out.recon, out.valid, *out.choices)

    flat = checkpoint(run, *points, T_AB, use_reentrant=False)
    return ImageLoss(list(flat[:n]), flat[n], flat[n + 1], list(flat[n + 2 :]))
