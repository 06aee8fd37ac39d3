"""Rigid transforms as batched homogeneous 4x4 matrices.

A transform ``T_AB`` maps point coordinates from frame A to frame B: ``p_B = T_AB p_A`` (the
paper's convention in eq. trans). Rotations come from kornia's conversions.
"""

from __future__ import annotations

import torch
from kornia.geometry.conversions import axis_angle_to_rotation_matrix

from depth360.utils.checks import check_shape


def make_transform(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """``rotation (B, 3, 3)``, ``translation (B, 3)`` -> ``(B, 4, 4)``."""
    check_shape("rotation", rotation, ("B", 3, 3))
    check_shape("translation", translation, (rotation.shape[0], 3))
    top = torch.cat([rotation, translation.unsqueeze(-1)], dim=-1)
    bottom = torch.zeros_like(top[:, :1, :])
    bottom[..., 3] = 1.0
    return torch.cat([top, bottom], dim=1)


def invert_transform(T: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid ``T (B, 4, 4)`` (uses R^T, exact for rotations)."""
    check_shape("T", T, ("B", 4, 4))
    R, t = T[:, :3, :3], T[:, :3, 3]
    Rt = R.transpose(1, 2)
    return make_transform(Rt, -(Rt @ t.unsqueeze(-1)).squeeze(-1))


def transform_points(T: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Apply ``T (B, 4, 4)`` to ``points (B, 3, ...)`` (any trailing layout, e.g. ``H, W`` or ``N``)."""
    check_shape("T", T, ("B", 4, 4))
    if points.dim() < 2 or points.shape[1] != 3 or points.shape[0] != T.shape[0]:
        raise ValueError(f"points: expected shape ({T.shape[0]}, 3, ...), got {tuple(points.shape)}")
    flat = points.reshape(points.shape[0], 3, -1)
    out = T[:, :3, :3] @ flat + T[:, :3, 3:]
    return out.reshape(points.shape)


def pose_from_axis_angle(
    axis_angle: torch.Tensor, translation: torch.Tensor, invert: bool = False
) -> torch.Tensor:
    """monodepth2's ``transformation_from_parameters``: ``(B, 3)``, ``(B, 3)`` -> ``(B, 4, 4)``.

    ``invert`` returns ``(R t)^-1``, which monodepth2 uses for frames before the target.
    """
    check_shape("axis_angle", axis_angle, ("B", 3))
    check_shape("translation", translation, (axis_angle.shape[0], 3))
    T = make_transform(axis_angle_to_rotation_matrix(axis_angle), translation)
    return invert_transform(T) if invert else T


def rotation_y(angle: float, *, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """``(3, 3)`` rotation about y by ``angle`` radians."""
    a = torch.tensor(angle, dtype=torch.float64)
    c, s = torch.cos(a), torch.sin(a)
    R = torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=torch.float64)
    return R.to(dtype)
