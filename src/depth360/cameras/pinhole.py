"""The pinhole camera (monodepth2's model) in normalised image coordinates.

``u = f_x X / Z + c_x``, ``v = f_y Y / Z + c_y`` with ``K`` expressed in Depth360's normalised
units (see :mod:`depth360.cameras.lenses` for the conversion from OpenCV pixel intrinsics and from
monodepth2's size-relative intrinsics).
"""

from __future__ import annotations

import torch

from depth360.cameras.base import CameraModel, in_image
from depth360.cameras.lenses import pixels_to_normalised_K
from depth360.utils.checks import check_finite, check_shape, value_checks_enabled


class PinholeCamera(CameraModel):
    """A batch of pinhole cameras.

    Args:
        K: ``(B, 3, 3)`` intrinsics in normalised image units (``fx = 2 f_px / W``,
            ``cx = 2 (c_px + 0.5) / W - 1``).
    """

    def __init__(self, K: torch.Tensor) -> None:
        check_shape("K", K, ("B", 3, 3))
        if value_checks_enabled():
            check_finite("K", K)
            if bool((K[:, 0, 0] <= 0).any()) or bool((K[:, 1, 1] <= 0).any()):
                raise ValueError("K: expected positive focal lengths K[0, 0], K[1, 1]")
        self.K = K

    @classmethod
    def from_pixels(cls, K_px: torch.Tensor, height: int, width: int, batch_size: int = 1) -> PinholeCamera:
        """From OpenCV pixel intrinsics ``(3, 3)`` of an ``height x width`` image."""
        fx, fy, cx, cy = pixels_to_normalised_K(K_px, height, width)
        return cls.from_normalised(fx, fy, cx, cy, batch_size=batch_size)

    @classmethod
    def from_relative(cls, K_rel: torch.Tensor, batch_size: int = 1) -> PinholeCamera:
        """From monodepth2's size-relative intrinsics.

        ``fx = 0.58`` means 0.58 W; ``cx = 0.5`` is the image centre.
        """
        K_rel = torch.as_tensor(K_rel, dtype=torch.float64)
        if K_rel.shape[-2:] not in ((3, 3), (4, 4)):
            raise ValueError(f"K_rel: expected shape (3, 3) or (4, 4), got {tuple(K_rel.shape)}")
        fx, fy = 2 * float(K_rel[0, 0]), 2 * float(K_rel[1, 1])
        cx, cy = 2 * float(K_rel[0, 2]) - 1, 2 * float(K_rel[1, 2]) - 1
        return cls.from_normalised(fx, fy, cx, cy, batch_size=batch_size)

    @classmethod
    def from_normalised(
        cls,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        *,
        batch_size: int = 1,
        dtype: torch.dtype = torch.float32,
    ) -> PinholeCamera:
        K = torch.tensor([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=dtype)
        return cls(K.expand(batch_size, 3, 3).clone())

    @property
    def batch_size(self) -> int:
        return int(self.K.shape[0])

    @property
    def dtype(self) -> torch.dtype:
        return self.K.dtype

    @property
    def device(self) -> torch.device:
        return self.K.device

    def to(self, *args, **kwargs) -> PinholeCamera:
        return PinholeCamera(self.K.to(*args, **kwargs))

    def unproject_uv(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_uv(uv)
        f = torch.stack([self.K[:, 0, 0], self.K[:, 1, 1]], -1).unsqueeze(1)
        c = torch.stack([self.K[:, 0, 2], self.K[:, 1, 2]], -1).unsqueeze(1)
        xy = (uv - c) / f
        rays = torch.cat([xy, torch.ones_like(xy[..., :1])], dim=-1)
        return rays, torch.ones_like(uv[..., 0], dtype=torch.bool)

    def project_points(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_points(points)
        z = points[..., 2]
        front = z > self.min_depth
        z_safe = torch.where(front, z, torch.ones_like(z))
        f = torch.stack([self.K[:, 0, 0], self.K[:, 1, 1]], -1).unsqueeze(1)
        c = torch.stack([self.K[:, 0, 2], self.K[:, 1, 2]], -1).unsqueeze(1)
        uv = f * points[..., :2] / z_safe.unsqueeze(-1) + c
        return uv, front & in_image(uv)
