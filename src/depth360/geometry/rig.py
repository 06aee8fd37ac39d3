"""The robot's spherical camera rig: front/back lens frames and the robot base frame.

Conventions (docs/design.md §2): lens frames x right, y down, z forward; the back lens frame is the front
frame turned 180 degrees about y (paper: "opposite around y") plus an optional lens-to-lens
translation. The robot frame is REP-103 (x forward, y left, z up) with its origin on the floor under
the base centre; the camera centre is ``h_cam`` above the floor and ``l_cam`` ahead of the base.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import torch

from depth360.geometry.transforms import invert_transform, make_transform, rotation_y, transform_points

if TYPE_CHECKING:  # cameras build on geometry, not the other way round
    from depth360.cameras.base import CameraModel


@dataclass(frozen=True)
class CameraRig:
    """Known rig geometry (all config values).

    Attributes:
        h_cam: camera height above the floor in metres (paper: 0.57).
        l_cam: camera offset ahead of the base centre in metres (paper: 0.12).
        back_offset: translation of the back lens centre in the *front* lens frame (metres).
    """

    h_cam: float = 0.57
    l_cam: float = 0.12
    back_offset: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        if not self.h_cam > 0:
            raise ValueError(f"h_cam: expected a positive camera height in metres, got {self.h_cam}")
        if len(self.back_offset) != 3:
            raise ValueError(f"back_offset: expected 3 values (x, y, z), got {self.back_offset!r}")

    def T_fb(self, *, dtype: torch.dtype = torch.float32, device=None) -> torch.Tensor:
        """``(4, 4)``: front lens frame -> back lens frame (``p_b = T_fb p_f``)."""
        R_bf = rotation_y(torch.pi, dtype=torch.float64)  # back axes expressed in front frame
        c = torch.tensor(self.back_offset, dtype=torch.float64)
        # p_b = R_bf^T (p_f - c)
        R = R_bf.T
        T = make_transform(R.unsqueeze(0), (-(R @ c)).unsqueeze(0))[0]
        T[:3, :3] = torch.round(T[:3, :3])  # exact +-1/0 entries for the 180-degree turn
        return T.to(dtype=dtype, device=device)

    def T_rf(self, *, dtype: torch.dtype = torch.float32, device=None) -> torch.Tensor:
        """``(4, 4)``: robot frame -> front lens frame (``p_f = T_rf p_r``)."""
        # Rows: x_cam = -y_robot, y_cam = -z_robot, z_cam = x_robot.
        R = torch.tensor([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]], dtype=torch.float64)
        centre = torch.tensor([self.l_cam, 0.0, self.h_cam], dtype=torch.float64)
        T = make_transform(R.unsqueeze(0), (-(R @ centre)).unsqueeze(0))[0]
        return T.to(dtype=dtype, device=device)

    def T_rb(self, *, dtype: torch.dtype = torch.float32, device=None) -> torch.Tensor:
        """``(4, 4)``: robot frame -> back lens frame."""
        return (self.T_fb(dtype=torch.float64) @ self.T_rf(dtype=torch.float64)).to(
            dtype=dtype, device=device
        )

    def T_r(self, lens: str, *, dtype: torch.dtype = torch.float32, device=None) -> torch.Tensor:
        """Robot -> lens frame for ``lens`` in ``{"f", "b"}`` (the paper's ``T_{r alpha}``)."""
        if lens == "f":
            return self.T_rf(dtype=dtype, device=device)
        if lens == "b":
            return self.T_rb(dtype=dtype, device=device)
        raise ValueError(f"lens: expected 'f' or 'b', got {lens!r}")

    def camera_motion(self, robot_pose: torch.Tensor) -> torch.Tensor:
        """Point transform ``T_AB`` between front lens frames from the robot's relative pose.

        Args:
            robot_pose: ``(B, 4, 4)`` pose of robot B in robot frame A (``p_A = P p_B``).

        Returns:
            ``(B, 4, 4)`` ``T_AB`` with ``p_{B^f} = T_AB p_{A^f}``.
        """
        T_rf = self.T_rf(dtype=robot_pose.dtype, device=robot_pose.device).expand_as(robot_pose)
        return T_rf @ invert_transform(robot_pose) @ invert_transform(T_rf)


def robot_frame_points(
    depth: torch.Tensor, cameras: list[CameraModel], T_r: list[torch.Tensor]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Back-project every lens and move the points into the robot frame (the fused 360-degree cloud).

    Args:
        depth: ``(B, L, 1, h, w)`` Z-depth of each lens.
        cameras: per lens, its batch of ``B`` cameras.
        T_r: per lens, ``(4, 4)`` robot frame -> lens frame (the rig's ``T_rf``, ``T_rb``).

    Returns:
        points ``(B, L, 3, h, w)`` in the robot frame and ``in_view (B, L, 1, h, w)`` (the camera model
        represents the pixel's ray).
    """
    b, n, _, h, w = depth.shape
    if len(cameras) != n or len(T_r) != n:
        raise ValueError(f"cameras, T_r: expected one per lens ({n}), got {len(cameras)} and {len(T_r)}")
    points, in_view = [], []
    for lens in range(n):
        rays, valid = cameras[lens].rays(h, w)
        p_lens = rays * depth[:, lens]
        T_lr = invert_transform(T_r[lens].to(depth).unsqueeze(0)).expand(b, 4, 4)
        points.append(transform_points(T_lr, p_lens))
        in_view.append(valid)
    return torch.stack(points, 1), torch.stack(in_view, 1)
