"""Simulator image/depth pairs (the images of J_depth): docs/data_layout.md §2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from depth360.data.io import (
    DataError,
    depth_problem,
    image_problem,
    list_frames,
    load_or_skip,
    problems_error,
    read_camera_json,
    read_dataset_header,
    read_depth,
    read_image,
    read_mask,
    read_split,
    split_message,
)
from depth360.data.resumable import sample_key
from depth360.data.transforms import lens_stack, range_per_z


class SimPairsDataset(Dataset):
    """RGB + GT Z-depth pairs of the environments of a split.

    Each item: ``image (L, 3, h, w)``, ``depth (L, 1, h, w)`` metres (0 = none), ``mask (L, 1, h, w)``
    (M and GT present), ``floor (L, 1, h, w)`` bool (zeros if the dataset has no floor masks),
    ``flipped`` (horizontal-flip augmentation; the depth flips with the image) and, where the true
    camera is known (``camera.json``), ``range (L, 1, h, w)``: GT distance along each pixel's ray.
    """

    N_LENSES = 2

    def __init__(
        self,
        root: str | Path,
        split: str,
        lens_size: tuple[int, int] = (128, 128),
        *,
        flip_prob: float = 0.0,
        on_error: str = "raise",
    ) -> None:
        if on_error not in ("raise", "skip"):
            raise ValueError(f"on_error: expected 'raise' or 'skip', got {on_error!r}")
        self.root = Path(root)
        self.header = read_dataset_header(self.root, "depth360-simpairs")
        self.image_size = (
            int(self.header.get("image_height", 128)),
            int(self.header.get("image_width", 256)),
        )
        self.lens_size = (int(lens_size[0]), int(lens_size[1]))
        self.flip_prob, self.skip = flip_prob, on_error == "skip"
        self.skipped: list[str] = []
        root_mask = self.root / "mask.png"
        default_mask = read_mask(root_mask, self.image_size) if root_mask.is_file() else None
        self.items: list[tuple[Path, Path, Path | None, np.ndarray]] = []
        # Every file this split reads is verified here, and every problem is reported at once.
        problems: list[tuple[object, str]] = []  # fatal: environments that cannot be read
        file_problems: list[tuple[object, str]] = []  # fatal unless skip mode drops the pairs
        for env in read_split(self.root, split):
            env_root = self.root / env
            if not env_root.is_dir():
                problems.append((env_root, "environment listed in the split is missing"))
                continue
            mask_path = env_root / "mask.png"
            try:
                if mask_path.is_file():
                    mask = read_mask(mask_path, self.image_size)
                elif default_mask is not None:
                    mask = default_mask
                else:
                    raise DataError(
                        f"{mask_path}: missing mask (and no mask.png at the dataset root {self.root})"
                    )
                frames = list_frames(env_root / "rgb")
            except DataError as exc:
                problems.append(split_message(exc))
                continue
            for rgb in frames:
                depth = env_root / "depth" / f"{rgb.stem}.png"
                if not depth.is_file():
                    depth = depth.with_suffix(".npy")
                floor = env_root / "floor" / f"{rgb.stem}.png"
                if not depth.is_file():
                    bad = (env_root / "depth", f"missing depth for frame {rgb.stem} (.png or .npy)")
                else:
                    bad = None
                    for path, why in (
                        (rgb, image_problem(rgb, self.image_size)),
                        (depth, depth_problem(depth, self.image_size)),
                        (
                            floor,
                            image_problem(floor, self.image_size, "floor mask") if floor.is_file() else None,
                        ),
                    ):
                        if why is not None:
                            bad = (path, why)
                            break
                if bad is not None:
                    file_problems.append(bad)
                    if self.skip:
                        self.skipped.append(f"{bad[0]}: {bad[1]}")
                    continue
                self.items.append((rgb, depth, floor if floor.is_file() else None, mask))
        if not self.skip:
            problems += file_problems
        if problems:
            raise problems_error(f"{self.root} (split '{split}')", problems)
        if not self.items:
            raise DataError(f"{self.root}: split '{split}' has no image/depth pairs")
        self.camera = read_camera_json(self.root / "camera.json") or read_camera_json(
            self.items[0][0].parent.parent / "camera.json"
        )
        # GT range (distance along the ray) where the true lens is known: the target of J_depth for
        # a range-predicting model and the headline fisheye metric.
        self.range_per_z = range_per_z(self.camera, self.image_size, self.N_LENSES)

    def __len__(self) -> int:
        return len(self.items)

    def _load(self, i: int, gen: torch.Generator | None = None) -> dict:
        rgb, depth_path, floor_path, mask = self.items[i]
        flip = self.flip_prob > 0 and bool(torch.rand((), generator=gen) < self.flip_prob)
        image = lens_stack(read_image(rgb, self.image_size), self.N_LENSES, self.lens_size, "image", flip)
        z = read_depth(depth_path, self.image_size)
        depth = lens_stack(z, self.N_LENSES, self.lens_size, "depth", flip)
        m = lens_stack(mask, self.N_LENSES, self.lens_size, "mask", flip)
        if floor_path is not None:
            floor = lens_stack(
                read_mask(floor_path, self.image_size), self.N_LENSES, self.lens_size, "depth", flip
            )
        else:
            floor = torch.zeros_like(m)
        item = {
            "image": image,
            "depth": depth,
            "mask": m & (depth > 0),
            "floor": floor,
            "flipped": torch.tensor(flip),
        }
        if self.range_per_z is not None:
            item["range"] = lens_stack(z * self.range_per_z, self.N_LENSES, self.lens_size, "depth", flip)
        return item

    def __getitem__(self, key: int | tuple[int, int]) -> dict:
        i, gen = sample_key(key)  # (i, seed): the flip from a seeded generator (resumable training)
        return load_or_skip(lambda j: self._load(j, gen), i, len(self.items), self.skip, self.root)
