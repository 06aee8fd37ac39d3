"""How sharply J_bimg prefers the true geometry: the photometric objective at GT and at wrong depths.

Self-supervised depth can only emerge where the true geometry is the clear minimum of J_bimg. This
module evaluates J_bimg on simulator sequences with the true lens and the reference relative pose
(exact on the simulator) for depth maps derived from GT: the GT itself, GT scaled, GT blurred (no
structure), a constant per image (no learning), so a setting (resolution, frame gap, reflection,
auto-masking) can be chosen where the objective rewards structure before anything is trained.

The same for the lens (:func:`lens_landscape`): J_bimg with the true geometry for the true lens and
perturbed ones, the ranges held at GT (a wrong lens then puts the points in the wrong directions), so a
setting can be checked to pin the lens before it is learned jointly (docs/lens.md).

``python scripts/jbimg_landscape.py [--lens]`` prints the tables of docs/ladder.md and docs/lens.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
import torch.nn.functional as F

from depth360.cameras import AxisymmetricCamera, Lens, axisymmetric_from_lens
from depth360.losses import blended_image_loss
from depth360.metrics import camera_errors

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
    lenses: Sequence[Lens] | Sequence[AxisymmetricCamera],
    z: torch.Tensor | None = None,
    *,
    automask: bool = False,
    n_segments: int = 32,
    warp=None,
    ranges: torch.Tensor | None = None,
) -> float:
    """J_bimg (blended, both lenses, scale 0) of Z-depth maps ``z (B, L, 1, h, w)`` of the batch's
    targets - or of ``ranges`` (distance along each pixel's ray) - with the true lenses (or one
    single-camera :class:`AxisymmetricCamera` per lens) and the batch's reference motion ``T_ref``.
    ``warp``: a :class:`~depth360.module.Depth360Module` of the lens size whose warps to use (made if
    None)."""
    if (z is None) == (ranges is None):
        raise ValueError("j_bimg: give exactly one of z (Z-depth) and ranges")
    b, n, _, h, w = (z if z is not None else ranges).shape
    if warp is None:
        warp = _warp_module((h, w))
    cams = [axisymmetric_from_lens(c, n_segments) if isinstance(c, Lens) else c for c in lenses]
    cams = [type(c)(c.b.expand(b, -1), c.h.expand(b, -1), c.r.expand(b, -1), c.o.expand(b, -1)) for c in cams]
    rays = [c.rays(h, w) for c in cams]
    if ranges is not None:
        points = [rays[a][0] / rays[a][0].norm(dim=1, keepdim=True) * ranges[:, a] for a in range(n)]
    else:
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


def lens_variants(lenses: Sequence[Lens], n_segments: int = 32) -> dict[str, list[AxisymmetricCamera]]:
    """Axisymmetric cameras per lens: the true lens, the learned camera's start (the head's mid-range
    output, about 7.6 degrees off on the simulator's lens), and the true lens with Part I's scale r
    (field of view) off by 1 % and 3 %, the optical axis o off by 0.03, the surface heights off by 10 %."""
    true = [axisymmetric_from_lens(lens, n_segments) for lens in lenses]
    start = AxisymmetricCamera.from_network(torch.full((1, 2 * n_segments + 4), 0.5))

    def changed(c: AxisymmetricCamera, r: float = 1.0, o: tuple[float, float] = (0.0, 0.0), h: float = 1.0):
        return AxisymmetricCamera(c.b, c.h * h, c.r * r, c.o + torch.tensor([o]), validate=False)

    return {
        "true": true,
        "start": [start for _ in lenses],
        "r x0.99": [changed(c, r=0.99) for c in true],
        "r x1.03": [changed(c, r=1.03) for c in true],
        "o_x +0.03": [changed(c, o=(0.03, 0.0)) for c in true],
        "h x1.1": [changed(c, h=1.1) for c in true],
    }


def lens_landscape(
    batch: dict[str, torch.Tensor], lenses: Sequence[Lens], *, automask: bool = True
) -> dict[str, tuple[float, float]]:
    """``{variant: (J_bimg, median ray-angle error in degrees of the worse lens)}`` for every camera of
    :func:`lens_variants`, the GT ranges held fixed (and the reference pose)."""
    warp = _warp_module(tuple(batch["range"].shape[-2:]))
    out = {}
    for name, cams in lens_variants(lenses).items():
        err = max(camera_errors(c, lens, 128)["ray_err_median_deg"] for c, lens in zip(cams, lenses))
        out[name] = (j_bimg(batch, cams, ranges=batch["range"], automask=automask, warp=warp), err)
    return out


def _warp_module(lens_size: tuple[int, int]):
    """The module whose warps (eq. trans) and rig J_bimg uses; its networks are never run."""
    from depth360.module import Depth360Module

    return Depth360Module(lens_size=lens_size)
