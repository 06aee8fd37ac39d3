"""Multi-view consistency of rendered frames: the simulator's measuring-instrument check.

Back-project frame A's GT Z-depth through the true lens, move the points by the GT robot poses into
a lens of frame B, project them with B's true lens and compare with what B stored there:

* photometric error: mean ``|I_A - I_B(warped)|`` over pixels valid in both, visible from both
  (B's depth agrees within 3 %) and off the reflective floor (the floor masks, grown by one pixel,
  of both frames) -- the floor's mirror image is view-dependent by design;
* depth error: median ``|Z_warped - Z_B| / Z_B`` over pixels valid in both (no visibility filter).

Also :func:`seam_error`: the colours both lenses of one frame see along the same rays (the ring
beyond 90 degrees of a lens wider than 180 degrees).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from depth360.cameras import Lens, pixel_grid
from depth360.geometry import CameraRig, se2_to_matrix


@dataclass
class View:
    """One stored frame: ``image (S, 2S, 3)`` float in [0, 1], ``depth (S, 2S)`` m, ``floor (S, 2S)``
    bool, ``mask (S, 2S)`` bool (the rigid mask), ``pose (3,)`` robot pose in the world."""

    image: np.ndarray
    depth: np.ndarray
    floor: np.ndarray
    mask: np.ndarray
    pose: np.ndarray


def _grow(mask: torch.Tensor) -> torch.Tensor:
    return F.max_pool2d(mask.float()[None, None], 3, 1, 1)[0, 0] > 0


def _shrink(mask: torch.Tensor) -> torch.Tensor:
    return ~_grow(~mask)


def lens_to_lens(rig: CameraRig, pose_a: np.ndarray, pose_b: np.ndarray, a: str, b: str) -> torch.Tensor:
    """``(4, 4)`` float64 ``T`` with ``p_{B, b} = T p_{A, a}`` for lenses ``a, b`` in ``{"f", "b"}``."""
    P = se2_to_matrix(torch.tensor(np.stack([pose_a, pose_b]), dtype=torch.float64))
    T_a, T_b = rig.T_r(a, dtype=torch.float64), rig.T_r(b, dtype=torch.float64)
    return T_b @ torch.linalg.inv(P[1]) @ P[0] @ torch.linalg.inv(T_a)


def warp_errors(
    view_a: View, view_b: View, lenses: dict[str, Lens], rig: CameraRig, a: str = "f", b: str = "f"
) -> dict[str, float]:
    """Errors of warping lens ``a`` of frame A into lens ``b`` of frame B (see the module doc).

    Returns:
        ``{"photometric", "depth_rel_median", "n_photometric", "n_depth"}``.
    """
    s = view_a.depth.shape[0]
    half = {"f": slice(0, s), "b": slice(s, 2 * s)}
    lens_a, lens_b = lenses[a], lenses[b]
    grid = pixel_grid(s, s, dtype=torch.float64)
    rays, _ = lens_a.unproject(grid)
    z_a = torch.from_numpy(view_a.depth[:, half[a]]).double()
    ok_a = torch.from_numpy(view_a.mask[:, half[a]]) & (z_a > 0) & (rays[..., 2] > 1e-6)
    floor_a = _grow(torch.from_numpy(view_a.floor[:, half[a]]))
    pts = rays / rays[..., 2:3].clamp_min(1e-6) * z_a.unsqueeze(-1)
    T = lens_to_lens(rig, view_a.pose, view_b.pose, a, b)
    pts_b = pts @ T[:3, :3].T + T[:3, 3]
    uv, ok_proj = lens_b.project(pts_b)

    def sample(img: np.ndarray, mode: str) -> torch.Tensor:
        t = torch.from_numpy(np.ascontiguousarray(img[:, half[b]])).double()
        t = t.unsqueeze(-1) if t.dim() == 2 else t
        out = F.grid_sample(
            t.permute(2, 0, 1)[None], uv[None], mode=mode, padding_mode="zeros", align_corners=False
        )
        return out[0].permute(1, 2, 0)

    z_b = sample(view_b.depth, "bilinear")[..., 0]
    mask_b = (
        sample(_shrink(torch.from_numpy(view_b.mask)).numpy().astype(np.float64), "nearest")[..., 0] > 0.5
    )
    floor_b = (
        sample(_grow(torch.from_numpy(view_b.floor)).numpy().astype(np.float64), "nearest")[..., 0] > 0.5
    )
    ok = ok_a & ok_proj & mask_b & (z_b > 0) & (pts_b[..., 2] > 0)
    rel = (pts_b[..., 2] - z_b).abs() / z_b.clamp_min(1e-6)
    visible = ok & (rel < 0.03) & ~floor_a & ~floor_b
    i_a = torch.from_numpy(view_a.image[:, half[a]]).double()
    i_b = sample(view_b.image, "bilinear")
    photo = (i_a - i_b).abs().mean(-1)[visible]
    return {
        "photometric": float(photo.mean()) if photo.numel() else float("nan"),
        "depth_rel_median": float(rel[ok].median()) if ok.any() else float("nan"),
        "n_photometric": int(visible.sum()),
        "n_depth": int(ok.sum()),
    }


def seam_error(
    image: np.ndarray, outside: np.ndarray, lenses: dict[str, Lens], rig: CameraRig
) -> dict[str, float]:
    """Front/back agreement where the two image circles overlap (lenses wider than 180 degrees).

    Args:
        image: ``(S, 2S, 3)`` frame in [0, 1].
        outside: ``(S, 2S)`` bool, pixels without scene RGB (outside the image circle, robot body).

    Returns:
        ``{"seam", "n"}``: mean absolute colour difference between front pixels beyond 90 degrees and the
        back image sampled along the same rays, and the number of such pixels.
    """
    s = image.shape[0]
    rays, valid = lenses["f"].unproject(pixel_grid(s, s, dtype=torch.float64))
    T_fb = rig.T_fb(dtype=torch.float64)
    uv, ok = lenses["b"].project(rays @ T_fb[:3, :3].T + T_fb[:3, 3])
    back_bad = _grow(_grow(torch.from_numpy(outside[:, s:])))
    bad = (
        F.grid_sample(back_bad.double()[None, None], uv[None], mode="nearest", align_corners=False)[0, 0]
        > 0.5
    )
    ring = valid & (rays[..., 2] < 0) & ok & ~bad & ~_grow(torch.from_numpy(outside[:, :s]))
    back = torch.from_numpy(np.ascontiguousarray(image[:, s:])).double().permute(2, 0, 1)[None]
    sampled = F.grid_sample(back, uv[None], mode="bilinear", align_corners=False)[0].permute(1, 2, 0)
    diff = (torch.from_numpy(image[:, :s]).double() - sampled).abs().mean(-1)[ring]
    return {"seam": float(diff.mean()) if diff.numel() else float("nan"), "n": int(ring.sum())}
