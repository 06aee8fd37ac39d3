"""The robot's body and the rays of its dual-fisheye rig.

The body is a turtlebot-like base (a vertical cylinder of radius ``base_radius`` up to
``base_height``, centred on the robot origin) and a thin mast under the camera. The camera sits above
the base (``l_cam`` < ``base_radius``), so the lenses see the base's top plate and the mast at the
bottom of their image circles. The body is rigid in the robot frame: which rays hit it, and where, is
computed once per rig (:class:`RigRays`) and gives the rigid mask.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from depth360.cameras import Lens, pixel_grid
from depth360.geometry import CameraRig, invert_transform


@dataclass(frozen=True)
class RobotBody:
    """Body dimensions (m) and its albedo."""

    base_radius: float = 0.177
    base_height: float = 0.42
    mast_radius: float = 0.018
    mast_top: float = 0.50
    albedo: float = 0.06

    def validate(self, rig: CameraRig, prefix: str = "robot") -> None:
        if not 0 < self.base_radius < 1.0:
            raise ValueError(f"{prefix}.base_radius: expected 0 < radius < 1 m, got {self.base_radius}")
        if not 0 < self.base_height < rig.h_cam - 0.05:
            raise ValueError(
                f"{prefix}.base_height: expected 0 < height < h_cam - 0.05 ({rig.h_cam - 0.05:.2f} m), "
                f"got {self.base_height}"
            )
        if not self.base_height <= self.mast_top < rig.h_cam - 0.02:
            raise ValueError(
                f"{prefix}.mast_top: expected base_height <= mast_top < h_cam - 0.02, got {self.mast_top}"
            )


def _cylinder_hit(
    o: torch.Tensor, d: torch.Tensor, cx: float, radius: float, z0: float, z1: float
) -> torch.Tensor:
    """Distance to a closed vertical cylinder (axis at ``(cx, 0)``) from outside or above, inf on a miss.

    Args:
        o: ``(3,)`` ray origin, d: ``(P, 3)`` unit directions (robot frame).
    """
    inf = torch.full_like(d[:, 0], math.inf)
    # Top cap.
    t_top = (z1 - o[2]) / d[:, 2]
    x, y = o[0] + t_top * d[:, 0] - cx, o[1] + t_top * d[:, 1]
    top = (t_top > 0) & (x * x + y * y <= radius * radius) & (o[2] > z1)
    t = torch.where(top, t_top, inf)
    # Side, entered from outside.
    ox, oy = float(o[0]) - cx, float(o[1])
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (ox * d[:, 0] + oy * d[:, 1])
    c = ox * ox + oy * oy - radius * radius
    disc = b * b - 4 * a * c
    t_side = (-b - torch.sqrt(disc.clamp_min(0))) / (2 * a).clamp_min(1e-12)
    z = o[2] + t_side * d[:, 2]
    side = (c > 0) & (disc >= 0) & (t_side > 0) & (z >= z0) & (z <= z1)
    return torch.minimum(t, torch.where(side, t_side, inf))


def body_distance(body: RobotBody, rig: CameraRig, origin: torch.Tensor, dirs: torch.Tensor) -> torch.Tensor:
    """``(P,)`` distance along robot-frame rays ``dirs (P, 3)`` from ``origin (3,)`` to the body.

    inf where a ray misses it.
    """
    t_base = _cylinder_hit(origin, dirs, 0.0, body.base_radius, 0.0, body.base_height)
    t_mast = _cylinder_hit(origin, dirs, rig.l_cam, body.mast_radius, body.base_height, body.mast_top)
    return torch.minimum(t_base, t_mast)


@dataclass
class LensRays:
    """Precomputed rays of one lens (robot frame), sub-samples and pixel centres.

    Attributes:
        origin: ``(3,)`` lens centre in the robot frame.
        R: ``(3, 3)`` lens -> robot rotation (``d_robot = R d_lens``).
        sub_dirs: ``(S*ss, S*ss, 3)`` unit sub-sample rays (robot frame), sub_valid in the image circle.
        sub_body: ``(S*ss, S*ss)`` distance to the body (inf: the ray sees the scene).
        dirs, valid, body: the same at pixel centres ``(S, S, ...)``.
        cos_axis: ``(S, S)`` cosine of the centre ray with the optical axis (Z = t * cos_axis).
    """

    origin: torch.Tensor
    R: torch.Tensor
    sub_dirs: torch.Tensor
    sub_valid: torch.Tensor
    sub_body: torch.Tensor
    dirs: torch.Tensor
    valid: torch.Tensor
    body: torch.Tensor
    cos_axis: torch.Tensor


@dataclass
class RigRays:
    """Both lenses of the rig at ``size x size`` pixels, ``ss x ss`` sub-samples per pixel."""

    size: int
    ss: int
    lenses: tuple[Lens, Lens]
    front: LensRays
    back: LensRays
    #: ``(S, 2 S)`` bool: the rigid mask (pixel has RGB, sees at most 90 degrees off-axis, no body).
    mask: torch.Tensor
    #: angular size of a sub-sample (radians, at the lens centre), for texture filtering.
    sub_angle: float


def lens_rays(
    lens: Lens, T_robot_lens: torch.Tensor, size: int, ss: int, body: RobotBody, rig: CameraRig
) -> LensRays:
    """Rays of ``lens`` mounted with ``T_robot_lens (4, 4)`` (robot -> lens)."""
    T_lr = invert_transform(T_robot_lens.to(torch.float64).unsqueeze(0))[0]
    R, origin = T_lr[:3, :3], T_lr[:3, 3]

    def rays(n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        d_lens, valid = lens.unproject(pixel_grid(n, n, dtype=torch.float64))
        d = (d_lens.reshape(-1, 3) @ R.T).reshape(n, n, 3)
        t_body = body_distance(body, rig, origin, d.reshape(-1, 3)).reshape(n, n)
        t_body = torch.where(valid, t_body, torch.full_like(t_body, math.inf))
        return d, valid, t_body, d_lens[..., 2]

    sd, sv, sb, _ = rays(size * ss)
    d, v, b, cos_axis = rays(size)
    return LensRays(
        origin.float(), R.float(), sd.float(), sv, sb.float(), d.float(), v, b.float(), cos_axis.float()
    )


def rig_rays(front: Lens, back: Lens, rig: CameraRig, size: int, ss: int, body: RobotBody) -> RigRays:
    """Precompute the rig's rays and its rigid mask (see :class:`RigRays`)."""
    lf = lens_rays(front, rig.T_rf(dtype=torch.float64), size, ss, body, rig)
    lb = lens_rays(back, rig.T_rb(dtype=torch.float64), size, ss, body, rig)
    masks = []
    for lr in (lf, lb):
        sub_ok = lr.sub_valid & torch.isinf(lr.sub_body)
        sub_ok = sub_ok.reshape(size, ss, size, ss).all(3).all(1)
        masks.append(lr.valid & torch.isinf(lr.body) & (lr.cos_axis > 0) & sub_ok)
    fov = max(front.fov_deg, back.fov_deg)
    circle = min(front.fx, front.fy, back.fx, back.fy) * float(front.rho(torch.tensor(math.radians(fov) / 2)))
    sub_angle = math.radians(fov) / (circle * size * ss) if circle > 0 else math.radians(fov) / (size * ss)
    return RigRays(size, ss, (front, back), lf, lb, torch.cat(masks, dim=1), sub_angle)
