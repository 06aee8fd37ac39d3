"""The robot footprint: floor points under the robot's past and future positions (J_fcl).

``Q_foot`` is a disc of floor points (diameter 0.5 m, 1400 points, docs/design.md §1) placed at the robot
positions within +-M_r steps of frame A, expressed in robot frame A. Projected through a camera it
gives the sparse GT depth ``D_bar`` of eq. (dabar) and its mask ``M_f``: where several points fall
in one pixel the nearest (smallest Z) wins.
"""

from __future__ import annotations

import math

import torch

from depth360.cameras.base import CameraModel, uv_to_pixel_index
from depth360.geometry.transforms import transform_points
from depth360.geometry.unicycle import se2_to_matrix
from depth360.utils.checks import check_shape


def footprint_disc(
    diameter: float = 0.5, n_points: int = 1400, *, dtype: torch.dtype = torch.float32
) -> torch.Tensor:
    """``(n_points, 3)`` points filling a floor disc uniformly (a Fermat / sunflower spiral).

    Deterministic, so the sparse GT depth is reproducible; z = 0 (the floor) in the robot frame.
    """
    if diameter <= 0 or n_points <= 0:
        raise ValueError(f"diameter, n_points: expected positive, got {diameter}, {n_points}")
    i = torch.arange(n_points, dtype=torch.float64) + 0.5
    radius = 0.5 * diameter * torch.sqrt(i / n_points)
    angle = i * math.pi * (3.0 - math.sqrt(5.0))
    pts = torch.stack(
        [radius * torch.cos(angle), radius * torch.sin(angle), torch.zeros_like(radius)], dim=-1
    )
    return pts.to(dtype)


def footprint_points(poses: torch.Tensor, disc: torch.Tensor) -> torch.Tensor:
    """Footprint discs at planar robot poses.

    Args:
        poses: ``(B, K, 3)`` poses ``(x, y, yaw)`` in robot frame A (e.g. steps -M_r..M_r).
        disc: ``(P, 3)`` footprint disc (:func:`footprint_disc`).

    Returns:
        ``(B, 3, K * P)`` points in robot frame A.
    """
    check_shape("poses", poses, ("B", "K", 3))
    check_shape("disc", disc, ("P", 3))
    T = se2_to_matrix(poses)  # (B, K, 4, 4)
    pts = T[..., :3, :3] @ disc.T.to(poses.dtype) + T[..., :3, 3:]  # (B, K, 3, P)
    return pts.permute(0, 2, 1, 3).reshape(poses.shape[0], 3, -1)


def sparse_depth(
    camera: CameraModel, points: torch.Tensor, height: int, width: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Rasterise camera-frame points into a sparse Z-depth map, nearest point per pixel.

    Args:
        camera: camera of the target image (batch ``B``).
        points: ``(B, 3, N)`` camera-frame points.

    Returns:
        depth ``(B, 1, H, W)`` (0 where empty) and mask ``(B, 1, H, W)`` bool (``M_f``).
    """
    check_shape("points", points, (camera.batch_size, 3, "N"))
    b = points.shape[0]
    uv, valid = camera.project(points.unsqueeze(-1))  # (B, N, 1, 2), (B, 1, N, 1)
    uv, valid = uv[:, :, 0], valid[:, 0, :, 0]
    idx = uv_to_pixel_index(uv, height, width)
    valid = valid & (idx[..., 0] >= 0) & (idx[..., 0] < width) & (idx[..., 1] >= 0) & (idx[..., 1] < height)
    flat = (idx[..., 1] * width + idx[..., 0]).clamp(0, height * width - 1)
    z = points[:, 2]
    inf = torch.full((b, height * width), math.inf, dtype=points.dtype, device=points.device)
    z_valid = torch.where(valid, z, torch.full_like(z, math.inf))
    depth = inf.scatter_reduce(1, flat, z_valid, reduce="amin", include_self=True)
    mask = torch.isfinite(depth)
    depth = torch.where(mask, depth, torch.zeros_like(depth))
    return depth.reshape(b, 1, height, width), mask.reshape(b, 1, height, width)


def footprint_depth(
    poses: torch.Tensor,
    valid: torch.Tensor,
    disc: torch.Tensor,
    T_robot_to_lens: torch.Tensor,
    camera: CameraModel,
    height: int,
    width: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sparse footprint depth D_bar of one lens (eq. dabar) through its camera.

    Args:
        poses: ``(B, K, 3)`` robot poses within +-M_r steps in robot frame A; valid ``(B, K)`` bool.
        disc: ``(P, 3)`` footprint disc; T_robot_to_lens ``(4, 4)`` robot frame -> the lens's frame.

    Returns:
        depth ``(B, 1, H, W)`` (Z, 0 where empty) and mask ``(B, 1, H, W)`` (``M_f``).
    """
    pts = footprint_points(poses, disc)  # (B, 3, K * P)
    keep = valid.repeat_interleave(disc.shape[0], dim=1).unsqueeze(1)  # (B, 1, K * P)
    pts = transform_points(T_robot_to_lens.unsqueeze(0).expand(poses.shape[0], 4, 4), pts)
    # Steps outside the sequence: put their points behind the lens, where projection rejects them.
    pts = torch.where(keep, pts, torch.tensor([0.0, 0.0, -1.0], device=pts.device).view(1, 3, 1))
    return sparse_depth(camera, pts, height, width)


def floor_z(rays: torch.Tensor, T_robot_to_lens: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Z-depth at which each pixel's ray meets the floor plane (z = 0 of the robot frame).

    The rasterised ``D_bar`` (:func:`footprint_depth`) holds, at each footprint pixel, the Z of a floor
    point that the current camera projects there; this is the same quantity as a differentiable
    function of the ray, so a lens that bends a ray changes where it meets the floor
    (``loss.fcl_target=ray``).

    Args:
        rays: ``(B, 3, H, W)`` rays scaled to Z = 1 (:meth:`CameraModel.rays`) in the lens frame.
        T_robot_to_lens: ``(4, 4)`` robot frame -> the lens's frame.

    Returns:
        Z ``(B, 1, H, W)`` (0 where the ray misses the floor) and hits ``(B, 1, H, W)`` bool.
    """
    check_shape("rays", rays, ("B", 3, "H", "W"))
    check_shape("T_robot_to_lens", T_robot_to_lens, (4, 4))
    T = T_robot_to_lens.to(rays.dtype)
    up, origin = T[:3, 2], T[:3, 3]  # the floor's normal and a floor point, in the lens frame
    # Points s * ray with up . (s * ray - origin) = 0: s = (up . origin) / (up . ray).
    denom = torch.einsum("c,bchw->bhw", up, rays).unsqueeze(1)
    num = torch.dot(up, origin)
    hits = (denom * num > 0) & (denom.abs() > 1e-6)
    z = torch.where(hits, num / torch.where(hits, denom, torch.ones_like(denom)), torch.zeros_like(denom))
    return z, hits


def footprint_target(
    poses: torch.Tensor,
    valid: torch.Tensor,
    disc: torch.Tensor,
    T_robot_to_lens: torch.Tensor,
    camera: CameraModel,
    height: int,
    width: int,
    rays: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """J_fcl's target of one lens: D_bar and M_f (:func:`footprint_depth`, without gradient); given the
    lens's ``rays`` ``(B, 3, H, W)``, D_bar's values are replaced by the Z at which each footprint pixel's
    ray meets the floor (:func:`floor_z`, differentiable in the rays), on M_f where the ray hits it."""
    with torch.no_grad():
        d_bar, m_f = footprint_depth(poses, valid, disc, T_robot_to_lens, camera, height, width)
    if rays is None:
        return d_bar, m_f
    z, hits = floor_z(rays, T_robot_to_lens)
    return z, m_f & hits
