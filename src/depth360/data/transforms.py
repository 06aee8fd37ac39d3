"""Array-level preprocessing shared by the loaders: lens splitting, resizing, flipping."""

from __future__ import annotations

import cv2
import numpy as np
import torch


def split_lenses(image: np.ndarray, n_lenses: int) -> list[np.ndarray]:
    """Split a side-by-side image ``(H, L*W, ...)`` into ``L`` lens images ``(H, W, ...)``."""
    h, w = image.shape[:2]
    if w % n_lenses:
        raise ValueError(f"image: width {w} is not divisible by the number of lenses {n_lenses}")
    step = w // n_lenses
    return [image[:, i * step : (i + 1) * step] for i in range(n_lenses)]


def resize_image(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-resample an ``(H, W, 3)`` float image to ``size = (h, w)``."""
    if image.shape[:2] == tuple(size):
        return image
    return cv2.resize(image, (size[1], size[0]), interpolation=cv2.INTER_AREA)


def resize_mask(mask: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize a bool mask conservatively: a pixel is valid only if all of its area was valid."""
    if mask.shape[:2] == tuple(size):
        return mask
    frac = cv2.resize(mask.astype(np.float32), (size[1], size[0]), interpolation=cv2.INTER_AREA)
    return frac >= 0.999


def resize_depth(depth: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize of a depth map (never mixes depths across edges or with 0 = none)."""
    if depth.shape[:2] == tuple(size):
        return depth
    if depth.dtype == bool:  # label maps (floor masks): OpenCV resizes uint8, not bool
        return cv2.resize(depth.astype(np.uint8), (size[1], size[0]), interpolation=cv2.INTER_NEAREST) > 0
    return cv2.resize(depth, (size[1], size[0]), interpolation=cv2.INTER_NEAREST)


def to_chw(image: np.ndarray) -> torch.Tensor:
    """``(H, W, C)`` or ``(H, W)`` array -> ``(C, H, W)`` tensor."""
    t = torch.from_numpy(np.ascontiguousarray(image))
    return t.permute(2, 0, 1) if t.dim() == 3 else t.unsqueeze(0)


def lens_stack(
    image: np.ndarray, n_lenses: int, size: tuple[int, int], kind: str = "image", flip: bool = False
) -> torch.Tensor:
    """Side-by-side array -> ``(L, C, h, w)`` tensor, resized per lens (and flipped horizontally).

    ``kind`` picks the resampling: ``image`` (area), ``mask`` (conservative area), ``depth`` (nearest).
    """
    resize = {"image": resize_image, "mask": resize_mask, "depth": resize_depth}[kind]
    lenses = [resize(x, size) for x in split_lenses(image, n_lenses)]
    if flip:
        lenses = [x[:, ::-1] for x in lenses]
    return torch.stack([to_chw(x) for x in lenses])


LENS_NAMES = ("front", "back")


def range_per_z(camera: dict | None, image_size: tuple[int, int], n_lenses: int) -> np.ndarray | None:
    """``range / Z`` (``1 / cos(theta)``) of every pixel of a stored side-by-side image, from the true
    camera (a ``camera.json`` dict, docs/data_layout.md §4).

    Range (distance along the ray) is the depth a fisheye evaluation reports: Z-depth tends to 0 at
    the 90-degree rim, where relative errors on Z say nothing about the scene. GT range is the GT
    Z-depth times this map at the pixel centres of the stored image.

    Returns:
        ``(H, L * W)`` float32, 0 where the true lens sees no point in front of it (theta >= 90 deg or
        outside its circle); None without a camera (no range GT then).
    """
    if not camera or "lenses" not in camera:
        return None
    from depth360.cameras import Lens, lens_rays

    h, w = image_size[0], image_size[1] // n_lenses
    names = LENS_NAMES[:n_lenses] if n_lenses == 2 else tuple(camera["lenses"])[:1]
    out = []
    for name in names:
        rays, valid = lens_rays(Lens.from_dict(camera["lenses"][name]["lens"]), h, w)
        cos = rays[..., 2]
        factor = torch.where(valid & (cos > 1e-9), 1.0 / cos.clamp_min(1e-9), torch.zeros_like(cos))
        out.append(factor.numpy().astype(np.float32))
    return np.concatenate(out, axis=1)
