"""Calibrated lenses as axisymmetric cameras, and ray-angle comparison between cameras.

:func:`axisymmetric_from_lens` uses the paper's "known" convention (Table II): breakpoints ``b`` at
equal intervals on [0, 1]; ``h``, ``r`` and ``o`` fixed to the calibrated lens.

Mapping a lens into the model: the XY plane is scaled so that the lens's 90-degree ray lands on the
unit circle (``rho_ref = g(90 deg)``). Lenses whose mapping never reaches 90 degrees (pinhole, narrow
Kannala-Brandt fits) are scaled so that the image's widest ray sits just inside the last interior
breakpoint, and the last segment drops to the rim. With ``w = rho / rho_ref`` the surface is
``z(w) = w / tan(theta(w rho_ref))`` (``z(0) = 1 / rho_ref``), sampled at the breakpoints. Should a
lens's sampled heights not be concave, the closest concave surface (pool-adjacent-violators on the
slopes) is used and the fit error reports what that costs.
"""

from __future__ import annotations

import math

import torch

from depth360.cameras.axisymmetric import AxisymmetricCamera
from depth360.cameras.base import CameraModel, pixel_grid
from depth360.cameras.lenses import Lens


def _concave_slopes(slopes: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Weighted isotonic regression making ``slopes (N,)`` non-increasing (pool adjacent violators)."""
    values: list[float] = []
    wsum: list[float] = []
    counts: list[int] = []
    for s, w in zip(slopes.tolist(), weights.tolist()):
        values.append(s)
        wsum.append(w)
        counts.append(1)
        while len(values) > 1 and values[-2] < values[-1]:
            v2, w2, c2 = values.pop(), wsum.pop(), counts.pop()
            v1, w1, c1 = values.pop(), wsum.pop(), counts.pop()
            values.append((v1 * w1 + v2 * w2) / (w1 + w2))
            wsum.append(w1 + w2)
            counts.append(c1 + c2)
    out = [v for v, c in zip(values, counts) for _ in range(c)]
    return torch.tensor(out, dtype=slopes.dtype)


def lens_reference_radius(lens: Lens, n_segments: int) -> float:
    """``rho_ref``: the lens's radial distance (focal units) placed at the rim ``w = 1``."""
    limit = lens.family_max_theta
    if limit >= math.pi / 2 and lens.family != "pinhole":
        return float(lens.rho(torch.tensor(math.pi / 2, dtype=torch.float64)))
    theta_img = min(lens.max_image_theta(), lens.half_fov, limit)
    rho_img = float(lens.rho(torch.tensor(theta_img, dtype=torch.float64)))
    w_target = 0.9 * (n_segments - 1) / n_segments
    return rho_img / w_target


def axisymmetric_from_lens(
    lens: Lens,
    n_segments: int = 32,
    *,
    batch_size: int = 1,
    dtype: torch.dtype = torch.float32,
    device: torch.device | str | None = None,
    lookup: str = "active",
) -> AxisymmetricCamera:
    """An :class:`AxisymmetricCamera` reproducing ``lens`` with ``n_segments`` equal-width segments."""
    if n_segments < 1:
        raise ValueError(f"n_segments: expected >= 1, got {n_segments}")
    rho_ref = lens_reference_radius(lens, n_segments)
    b = torch.linspace(0.0, 1.0, n_segments + 1, dtype=torch.float64)
    theta, ok = lens.theta(b[1:-1] * rho_ref)
    if not bool(ok.all()) or bool((theta >= math.pi / 2).any()):
        raise ValueError(f"lens: the {lens.family} mapping is not invertible over the model's radius range")
    h = torch.empty_like(b)
    h[0] = 1.0 / rho_ref
    h[1:-1] = b[1:-1] / torch.tan(theta)
    h[-1] = 0.0
    db = b[1:] - b[:-1]
    slopes = (h[1:] - h[:-1]) / db
    if bool((slopes[1:] > slopes[:-1] + 1e-12).any()) or bool((slopes > 0).any()):
        slopes = _concave_slopes(slopes.clamp(max=0.0), db)
        # Re-integrate from the rim (h_N = 0) so the endpoint constraint holds exactly.
        h = torch.cat([torch.flip(torch.cumsum(torch.flip(-slopes * db, [0]), 0), [0]), h.new_zeros(1)])
    r = torch.tensor([lens.fx * rho_ref, lens.fy * rho_ref], dtype=torch.float64)
    o = torch.tensor([-lens.cx / r[0], -lens.cy / r[1]], dtype=torch.float64)

    def batch(t: torch.Tensor) -> torch.Tensor:
        return t.to(dtype=dtype, device=device).unsqueeze(0).expand(batch_size, -1).clone()

    return AxisymmetricCamera(batch(b), batch(h), batch(r), batch(o), lookup=lookup)  # type: ignore[arg-type]


def lens_rays(
    lens: Lens, height: int, width: int, *, dtype: torch.dtype = torch.float64
) -> tuple[torch.Tensor, torch.Tensor]:
    """Unit rays ``(H, W, 3)`` of every pixel centre and the lens's valid mask ``(H, W)``."""
    return lens.unproject(pixel_grid(height, width, dtype=dtype))


def ray_angle_error(
    camera: CameraModel,
    lens: Lens,
    height: int = 512,
    width: int = 512,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Angle between each pixel's ray under ``camera`` and under the true ``lens``.

    Returns:
        errors ``(B, H, W)`` in degrees and the mask ``(B, H, W)`` of pixels the true lens sees
        (for a fisheye: its image circle, up to 90 degrees). Pixels there that ``camera`` puts out of
        view count with the angle to its rim ray, so a model that covers too little is penalised.
    """
    rays, _ = camera.rays(height, width)
    rays = rays.to(torch.float64).permute(0, 2, 3, 1)
    rays = rays / torch.linalg.vector_norm(rays, dim=-1, keepdim=True)
    true, true_valid = lens_rays(lens, height, width)
    cos = (rays * true.unsqueeze(0)).sum(-1).clamp(-1.0, 1.0)
    # atan2 of |cross| and dot keeps precision for tiny angles.
    cross = torch.linalg.vector_norm(torch.cross(rays, true.unsqueeze(0).expand_as(rays), dim=-1), dim=-1)
    err = torch.rad2deg(torch.atan2(cross, cos))
    theta_true = torch.acos(true[..., 2].clamp(-1, 1))
    mask = (true_valid & (theta_true <= math.pi / 2)).unsqueeze(0).expand_as(err)
    return err, mask


def max_ray_angle_error(camera: CameraModel, lens: Lens, height: int = 512, width: int = 512) -> torch.Tensor:
    """``(B,)`` max ray-angle error in degrees over the pixels the true lens sees."""
    err, mask = ray_angle_error(camera, lens, height, width)
    return torch.where(mask, err, torch.zeros_like(err)).flatten(1).amax(1)
