"""The half-sphere camera of the paper's monodepth2 baseline (eqs. XY_app, xy_app).

The UV coordinate is taken as the XY coordinate and the projection surface is the unit
half-sphere (Courbon et al. 2007's generic model with the sphere's centre at the lens):

* back-projection: ``X = Z u / sqrt(1 - u^2 - v^2)``, ``Y = Z v / sqrt(1 - u^2 - v^2)``;
* projection: ``u = X / |P|``, ``v = Y / |P|``.

It has no parameters; it equals an orthographic 180-degree fisheye filling the image square.
"""

from __future__ import annotations

import torch

from depth360.cameras.base import CameraModel, in_image


class HalfSphereCamera(CameraModel):
    """A batch of ``batch_size`` identical half-sphere cameras."""

    def __init__(
        self, batch_size: int, *, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
    ) -> None:
        if batch_size <= 0:
            raise ValueError(f"batch_size: expected a positive integer, got {batch_size}")
        self._batch = int(batch_size)
        self._device = torch.device(device) if device is not None else torch.device("cpu")
        self._dtype = dtype

    @property
    def batch_size(self) -> int:
        return self._batch

    @property
    def dtype(self) -> torch.dtype:
        return self._dtype

    @property
    def device(self) -> torch.device:
        return self._device

    def unproject_uv(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_uv(uv)
        r2 = (uv * uv).sum(-1)
        valid = r2 < 1.0
        eps = torch.finfo(uv.dtype).tiny ** 0.5
        z = torch.sqrt((1.0 - r2).clamp_min(eps))
        rays = torch.cat([uv / z.unsqueeze(-1), torch.ones_like(z).unsqueeze(-1)], dim=-1)
        return rays, valid

    def project_points(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_points(points)
        tiny = torch.finfo(points.dtype).tiny ** 0.5
        norm = torch.sqrt((points * points).sum(-1) + tiny * tiny)
        uv = points[..., :2] / norm.unsqueeze(-1)
        valid = (points[..., 2] > self.min_depth) & in_image(uv)
        return uv, valid
