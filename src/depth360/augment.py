"""monodepth2's colour augmentation of the network inputs (the loss targets stay unchanged)."""

from __future__ import annotations

import kornia.augmentation as KA
import torch
from torch import nn

from depth360.config import AugmentConfig


class ColourAugment(nn.Module):
    """Colour-jitter the network inputs, one draw per sample shared by all its images.

    Each group passed to :meth:`forward` is ``(B, ..., 3, h, w)`` with ``w = lens_width``; the images
    of a sample are tiled side by side so kornia draws one set of parameters per sample. In eval mode
    (or with ``color_prob <= 0``) the groups come back unchanged.
    """

    def __init__(self, cfg: AugmentConfig, lens_width: int) -> None:
        super().__init__()
        self.cfg, self.lens_width = cfg, int(lens_width)
        self.jitter = KA.ColorJitter(cfg.brightness, cfg.contrast, cfg.saturation, cfg.hue, p=cfg.color_prob)

    def forward(self, *groups: torch.Tensor) -> list[torch.Tensor]:
        if not self.training or self.cfg.color_prob <= 0:
            return list(groups)
        b = groups[0].shape[0]
        flat = [g.reshape(b, -1, *g.shape[-3:]) for g in groups]
        counts = [f.shape[1] for f in flat]
        tiled = torch.cat([torch.cat(list(f.unbind(1)), dim=-1) for f in flat], dim=-1)
        out = self.jitter(tiled)
        pieces = out.split(self.lens_width, dim=-1)
        result, start = [], 0
        for g, c in zip(groups, counts):
            result.append(torch.stack(pieces[start : start + c], 1).reshape(g.shape))
            start += c
        return result


__all__ = ["ColourAugment"]
