"""The dual-fisheye frame as one equirectangular panorama (``model.pose_input=panorama``).

Side by side, the two fisheye images move in curved, opposite directions when the robot turns; in a
panorama whose longitude runs about the camera's y axis (the robot's yaw axis, docs/design.md §2) a
turn is a horizontal shift, which a convolutional pose network reads like any translation.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F

from depth360.utils.checks import check_shape


def panorama_rays(
    height: int, width: int, *, device=None, dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """Unit directions of an equirectangular panorama's pixel centres, in the front lens's frame.

    Longitude about the y axis from -180 to 180 degrees (0 on the front lens's optical axis, +90 to the
    right), latitude from -90 (up, y down) to +90 degrees.

    Returns:
        ``(3, height, width)``.
    """
    lon = (torch.arange(width, device=device, dtype=torch.float64) + 0.5) * (2 * torch.pi / width) - torch.pi
    lat = (torch.arange(height, device=device, dtype=torch.float64) + 0.5) * (
        torch.pi / height
    ) - torch.pi / 2
    lat, lon = torch.meshgrid(lat, lon, indexing="ij")
    rays = torch.stack([lat.cos() * lon.sin(), lat.sin(), lat.cos() * lon.cos()])
    return rays.to(dtype)


def panorama_grids(
    cameras: Sequence, R_fb: torch.Tensor, size: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Where each panorama pixel is read: the front lens for directions ahead (z >= 0), the back lens
    for the rest.

    Args:
        cameras: the front and the back lens's camera batches (B each).
        R_fb: ``(3, 3)`` front lens frame -> back lens frame rotation.
        size: ``(H, W)`` of the panorama.

    Returns:
        ``grid_sample`` grids into the front and the back image ``(B, H, W, 2)`` and ``(1, 1, H, W)``
        bool, the pixel is read from the front image.
    """
    if len(cameras) != 2:
        raise ValueError(
            f"panorama_grids: expected the front and the back lens's cameras, got {len(cameras)}"
        )
    front, back = cameras
    rays = panorama_rays(*size, device=R_fb.device, dtype=R_fb.dtype)
    b = front.batch_size
    grid_f, _ = front.project(rays.expand(b, -1, -1, -1))
    grid_b, _ = back.project(torch.einsum("ij,jhw->ihw", R_fb, rays).expand(b, -1, -1, -1))
    return grid_f, grid_b, (rays[2] >= 0).view(1, 1, *size)


def panorama_view(
    images: torch.Tensor, grids: tuple[torch.Tensor, torch.Tensor, torch.Tensor]
) -> torch.Tensor:
    """The panorama of a dual-fisheye frame.

    Args:
        images: ``(B, 2, C, h, w)`` front and back lens images.
        grids: :func:`panorama_grids` of the frame's cameras.

    Returns:
        ``(B, C, H, W)`` (bilinear, border padding).
    """
    check_shape("images", images, ("B", 2, "C", "h", "w"))
    grid_f, grid_b, front = grids
    sample = dict(mode="bilinear", padding_mode="border", align_corners=False)
    return torch.where(
        front, F.grid_sample(images[:, 0], grid_f, **sample), F.grid_sample(images[:, 1], grid_b, **sample)
    )
