"""How sharply J_bimg prefers the true geometry: the photometric objective at GT and at wrong depths.

Self-supervised depth can only emerge where the true geometry is the clear minimum of J_bimg. This
module evaluates J_bimg on simulator sequences with the true lens and the reference relative pose
(exact on the simulator) for depth maps derived from GT: the GT itself, GT scaled, GT blurred (no
structure), a constant per image (no learning), so a setting (resolution, frame gap, reflection,
auto-masking) can be chosen where the objective rewards structure before anything is trained.

``python scripts/jbimg_landscape.py`` prints the table of docs/ladder.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
import torch.nn.functional as F

from depth360.cameras import Lens, axisymmetric_from_lens
from depth360.losses import blended_image_loss

#: The depth maps compared, each a function of the GT Z-depth and GT range (see :func:`depth_variants`).
VARIANTS = ("gt", "gt_x0.5", "gt_x2", "gt_blurred", "constant")


def load_batch(
    root: str | Path, split: str, lens_size: int, n_g: int, samples: int, seed: int = 0
) -> tuple[dict[str, torch.Tensor], list[Lens]]:
    """``samples`` evenly spaced training items of a GS-style split (with their GT Z and range) and
    the true lenses of its ``camera.json``. Item ``i``'s source draw is seeded by ``seed + i``."""
    from depth360.data import GSSequenceDataset

    train = GSSequenceDataset(root, split, (lens_size, lens_size), mode="train", n_g=n_g, m_r=1)
    evals = GSSequenceDataset(root, split, (lens_size, lens_size), mode="eval")
    if train.camera is None:
        raise ValueError(f"{root}: no camera.json, the true lens is needed")
    step = max(1, len(train) // samples)
    items = []
    for k, i in enumerate(range(0, len(train), step)[:samples]):
        torch.manual_seed(seed + k)
        item = train[i]
        gt = evals[evals.index.index(train.index[i])]
        item["depth"], item["range"] = gt["depth"], gt["range"]
        items.append(item)
    batch = {key: torch.stack([it[key] for it in items]) for key in items[0] if key != "skipped"}
    lenses = [Lens.from_dict(train.camera["lenses"][n]["lens"]) for n in ("front", "back")]
    return batch, lenses


def depth_variants(z: torch.Tensor, rng: torch.Tensor, valid: torch.Tensor) -> dict[str, torch.Tensor]:
    """Z-depth maps ``(B, L, 1, h, w)`` of each variant: ``gt``; ``gt_x0.5`` / ``gt_x2`` (scaled);
    ``gt_blurred`` (range box-blurred over 9x9 valid pixels: the scale right, the structure gone);
    ``constant`` (each image's median range everywhere: what an untrained network predicts)."""
    b, n = z.shape[:2]
    cos = torch.where(valid, z / rng.clamp_min(1e-9), torch.zeros_like(z))
    flat_r, flat_v = rng.flatten(0, 1), valid.flatten(0, 1).float()
    blur = F.avg_pool2d(flat_r * flat_v, 9, 1, 4) / F.avg_pool2d(flat_v, 9, 1, 4).clamp_min(1e-6)
    blurred = blur.view_as(rng) * cos
    med = torch.stack([rng[i][valid[i]].median() for i in range(b)]).view(b, 1, 1, 1, 1)
    return {
        "gt": z,
        "gt_x0.5": 0.5 * z,
        "gt_x2": 2.0 * z,
        "gt_blurred": blurred,
        "constant": med * cos,
    }


def j_bimg(
    batch: dict[str, torch.Tensor],
    lenses: Sequence[Lens],
    z: torch.Tensor,
    *,
    automask: bool = False,
    n_segments: int = 32,
    warp=None,
) -> float:
    """J_bimg (blended, both lenses, scale 0) of Z-depth maps ``z (B, L, 1, h, w)`` of the batch's
    targets, with the true lenses and the batch's reference motion ``T_ref``. ``warp``: a
    :class:`~depth360.module.Depth360Module` of the lens size whose warps to use (made if None)."""
    b, n, _, h, w = z.shape
    if warp is None:
        warp = _warp_module((h, w))
    cams = [axisymmetric_from_lens(lens, n_segments) for lens in lenses]
    cams = [type(c)(c.b.expand(b, -1), c.h.expand(b, -1), c.r.expand(b, -1), c.o.expand(b, -1)) for c in cams]
    rays = [c.rays(h, w) for c in cams]
    points = [rays[a][0] * z[:, a] for a in range(n)]
    with torch.no_grad():
        recon, valid = warp.reconstructions(points, cams, batch["T_ref"], batch["sources"], batch["mask"])
        total = 0.0
        for a in range(n):
            scored = batch["mask"][:, a] & (batch["depth"][:, a] > 0) & rays[a][1]
            loss, _ = blended_image_loss(
                recon[:, a],
                valid[:, a],
                batch["target"][:, a],
                scored,
                identity_sources=batch["sources"][:, :, a] if automask else None,
            )
            total += float(loss)
    return total / n


def landscape(
    batch: dict[str, torch.Tensor], lenses: Sequence[Lens], *, automask: bool = False
) -> dict[str, float]:
    """J_bimg of every variant of :func:`depth_variants` (``{variant: value}``)."""
    valid = (batch["depth"] > 0) & (batch["range"] > 0)
    variants = depth_variants(batch["depth"], batch["range"], valid)
    warp = _warp_module(tuple(batch["depth"].shape[-2:]))
    return {k: j_bimg(batch, lenses, v, automask=automask, warp=warp) for k, v in variants.items()}


def _warp_module(lens_size: tuple[int, int]):
    """The module whose warps (eq. trans) and rig J_bimg uses; its networks are never run."""
    from depth360.module import Depth360Module

    return Depth360Module(lens_size=lens_size)
