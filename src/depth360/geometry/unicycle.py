"""Exact integration of reference velocities (unicycle model) into relative robot poses.

Over a step of duration ``dt`` with constant forward speed ``v`` and yaw rate ``omega`` the robot
moves on a circular arc: with ``a = omega dt``,

    dx = v dt sin(a) / a,   dy = v dt (1 - cos a) / a,   dyaw = a

in the frame at the step's start. Both ratios are written with ``sinc`` so that ``omega -> 0`` is
exact (straight line) without cancellation. Steps compose as SE(2) poses.
"""

from __future__ import annotations

import torch

from depth360.utils.checks import check_finite, check_shape


def _sinc(x: torch.Tensor) -> torch.Tensor:
    """``sin(x) / x`` with the limit 1 at 0 (torch.sinc is normalised by pi)."""
    return torch.sinc(x / torch.pi)


def step_motion(v: torch.Tensor, omega: torch.Tensor, dt: torch.Tensor) -> torch.Tensor:
    """Relative SE(2) motion ``(..., 3) = (dx, dy, dyaw)`` of one constant-velocity step."""
    a = omega * dt
    dist = v * dt
    dx = dist * _sinc(a)
    dy = dist * (0.5 * a) * _sinc(0.5 * a) ** 2  # (1 - cos a) / a = (a / 2) sinc(a / 2)^2
    return torch.stack([dx, dy, a], dim=-1)


def compose_se2(p: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """``p (+) q`` for ``(..., 3)`` poses ``(x, y, yaw)``: q expressed in p's frame."""
    c, s = torch.cos(p[..., 2]), torch.sin(p[..., 2])
    x = p[..., 0] + c * q[..., 0] - s * q[..., 1]
    y = p[..., 1] + s * q[..., 0] + c * q[..., 1]
    return torch.stack([x, y, p[..., 2] + q[..., 2]], dim=-1)


def invert_se2(p: torch.Tensor) -> torch.Tensor:
    c, s = torch.cos(p[..., 2]), torch.sin(p[..., 2])
    x = -(c * p[..., 0] + s * p[..., 1])
    y = s * p[..., 0] - c * p[..., 1]
    return torch.stack([x, y, -p[..., 2]], dim=-1)


def integrate_trajectory(v: torch.Tensor, omega: torch.Tensor, dt: torch.Tensor | float) -> torch.Tensor:
    """Poses after each step, relative to the start.

    Args:
        v, omega: ``(B, K)`` forward speed (m/s) and yaw rate (rad/s) of each step.
        dt: ``(B, K)`` or scalar step durations (s).

    Returns:
        ``(B, K + 1, 3)`` poses ``(x, y, yaw)``; entry 0 is the identity.
    """
    check_shape("v", v, ("B", "K"))
    check_shape("omega", omega, tuple(v.shape))
    dt = torch.as_tensor(dt, dtype=v.dtype, device=v.device).expand_as(v)
    for name, t in (("v", v), ("omega", omega), ("dt", dt)):
        check_finite(name, t)
    steps = step_motion(v, omega, dt)
    poses = [torch.zeros_like(steps[:, 0])]
    for k in range(steps.shape[1]):
        poses.append(compose_se2(poses[-1], steps[:, k]))
    return torch.stack(poses, dim=1)


def se2_to_matrix(pose: torch.Tensor) -> torch.Tensor:
    """``(..., 3)`` planar poses -> ``(..., 4, 4)`` robot-frame transforms (z up, floor at z = 0)."""
    c, s = torch.cos(pose[..., 2]), torch.sin(pose[..., 2])
    T = torch.zeros(*pose.shape[:-1], 4, 4, dtype=pose.dtype, device=pose.device)
    T[..., 0, 0], T[..., 0, 1], T[..., 1, 0], T[..., 1, 1] = c, -s, s, c
    T[..., 2, 2] = 1.0
    T[..., 3, 3] = 1.0
    T[..., 0, 3], T[..., 1, 3] = pose[..., 0], pose[..., 1]
    return T


def relative_pose(
    v: torch.Tensor, omega: torch.Tensor, dt: torch.Tensor | float, forward: torch.Tensor | bool = True
) -> torch.Tensor:
    """Pose of frame B in robot frame A from the velocities of the steps between them.

    Args:
        v, omega, dt: ``(B, K)`` velocities of the steps from the earlier to the later frame
            (``dt`` may be a scalar); zero-padded steps (``v = omega = 0``) are no-ops.
        forward: ``(B,)`` bool or a bool: True if B is after A (integrate forwards), False if B is
            before A (the pose is inverted).

    Returns:
        ``(B, 3)`` planar pose ``(x, y, yaw)`` of B in A.
    """
    end = integrate_trajectory(v, omega, dt)[:, -1]
    forward = torch.as_tensor(forward, device=end.device).expand(end.shape[0])
    return torch.where(forward.unsqueeze(-1), end, invert_se2(end))
