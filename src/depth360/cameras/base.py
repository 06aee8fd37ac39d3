"""The interface every camera model implements.

Conventions (design notes §2): camera frame x right, y down, z forward; image coordinates
``(u, v)`` normalised to [-1, 1] with the origin at the image centre, exactly ``grid_sample``'s
convention with ``align_corners=False`` (pixel ``i`` of ``W`` has its centre at
``u = (2 i + 1) / W - 1``). Depth is Z (distance along the optical axis), not range.

A camera is a batch of ``B`` cameras (one per image): parameters carry a leading batch dimension.
Subclasses implement two point-wise maps on flattened points and inherit the image-shaped API:

* ``unproject_uv(uv (B, N, 2)) -> rays (B, N, 3) with Z = 1, valid (B, N)``
* ``project_points(points (B, N, 3)) -> uv (B, N, 2), valid (B, N)``
"""

from __future__ import annotations

import abc

import torch

from depth360.utils.checks import check_finite, check_range, check_shape


def pixel_grid(
    height: int, width: int, *, device: torch.device | str | None = None, dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """Normalised pixel-centre coordinates of an ``height x width`` image.

    Returns:
        ``(H, W, 2)`` with ``[..., 0] = u`` (columns) and ``[..., 1] = v`` (rows) in (-1, 1).
    """
    if height <= 0 or width <= 0:
        raise ValueError(f"height, width: expected positive image size, got {height}x{width}")
    u = (2.0 * torch.arange(width, device=device, dtype=dtype) + 1.0) / width - 1.0
    v = (2.0 * torch.arange(height, device=device, dtype=dtype) + 1.0) / height - 1.0
    vv, uu = torch.meshgrid(v, u, indexing="ij")
    return torch.stack([uu, vv], dim=-1)


def uv_to_pixel_index(uv: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Integer ``(col, row)`` of the pixel that contains each normalised coordinate.

    Args:
        uv: ``(..., 2)`` normalised coordinates.

    Returns:
        ``(..., 2)`` int64 indices; coordinates outside the image give indices outside
        ``[0, W) x [0, H)`` (callers mask them).
    """
    col = torch.floor((uv[..., 0] + 1.0) * (0.5 * width))
    row = torch.floor((uv[..., 1] + 1.0) * (0.5 * height))
    return torch.stack([col, row], dim=-1).long()


def in_image(uv: torch.Tensor) -> torch.Tensor:
    """``(..., 2) -> (...)`` bool: the coordinate lies inside the image square [-1, 1]^2."""
    return (uv[..., 0].abs() <= 1.0) & (uv[..., 1].abs() <= 1.0)


class CameraModel(abc.ABC):
    """A batch of central cameras with the Depth360 image convention."""

    #: Small positive depth below which a point counts as behind (or on) the lens plane.
    min_depth: float = 1e-6

    @property
    @abc.abstractmethod
    def batch_size(self) -> int: ...

    @property
    @abc.abstractmethod
    def dtype(self) -> torch.dtype: ...

    @property
    @abc.abstractmethod
    def device(self) -> torch.device: ...

    @abc.abstractmethod
    def unproject_uv(self, uv: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``uv (B, N, 2)`` -> ``rays (B, N, 3)`` scaled to Z = 1, ``valid (B, N)`` bool."""

    @abc.abstractmethod
    def project_points(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``points (B, N, 3)`` -> ``uv (B, N, 2)``, ``valid (B, N)`` bool (in view and in image)."""

    # ----------------------------------------------------------------- image-shaped interface
    def rays(self, height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
        """Rays through every pixel centre, scaled to Z = 1.

        Returns:
            rays ``(B, 3, H, W)`` and valid ``(B, 1, H, W)`` (pixel sees a point in front of the lens).
        """
        grid = pixel_grid(height, width, device=self.device, dtype=self.dtype)
        uv = grid.reshape(1, -1, 2).expand(self.batch_size, -1, -1)
        rays, valid = self.unproject_uv(uv)
        rays = rays.transpose(1, 2).reshape(self.batch_size, 3, height, width)
        return rays, valid.reshape(self.batch_size, 1, height, width)

    def in_view(self, height: int, width: int) -> torch.Tensor:
        """``(B, 1, H, W)`` bool: pixels whose ray the model can represent."""
        return self.rays(height, width)[1]

    def backproject(self, depth: torch.Tensor) -> torch.Tensor:
        """Camera-frame points of a Z-depth map.

        Args:
            depth: ``(B, 1, H, W)`` Z-depth, finite and >= 0.

        Returns:
            points ``(B, 3, H, W)``. Pixels that are out of view (see :meth:`in_view`) get finite
            but meaningless points; mask them.
        """
        dims = check_shape("depth", depth, (self.batch_size, 1, "H", "W"))
        check_range("depth", depth, 0.0, what="depth")
        rays, _ = self.rays(dims["H"], dims["W"])
        return rays * depth

    def project(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Project camera-frame points to normalised image coordinates.

        Args:
            points: ``(B, 3, H, W)`` camera-frame points (any ``H x W`` layout of points).

        Returns:
            grid ``(B, H, W, 2)`` for ``grid_sample(align_corners=False)`` and valid
            ``(B, 1, H, W)`` bool (in front of the lens, inside the model's view and the image).
        """
        dims = check_shape("points", points, (self.batch_size, 3, "H", "W"))
        check_finite("points", points)
        b, h, w = self.batch_size, dims["H"], dims["W"]
        flat = points.reshape(b, 3, h * w).transpose(1, 2)
        uv, valid = self.project_points(flat)
        return uv.reshape(b, h, w, 2), valid.reshape(b, 1, h, w)

    # ----------------------------------------------------------------- helpers for subclasses
    def _check_uv(self, uv: torch.Tensor) -> None:
        check_shape("uv", uv, (self.batch_size, None, 2))

    def _check_points(self, points: torch.Tensor) -> None:
        check_shape("points", points, (self.batch_size, None, 3))
