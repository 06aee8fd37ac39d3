"""GS-style sequence datasets (GO Stanford, your own robot runs, the simulator's ``real`` domain).

Layout: docs/data_layout.md §1. A training sample is a target frame A and a source frame B drawn
uniformly within +-N_g steps (paper: N_g = 5), both lenses of each, the mask M, the reference
transform T_bar_AB integrated from the velocities (unicycle arcs) and the robot footprint poses
within +-M_r steps, from which the module rasterises the sparse floor depth D_bar through its
current camera (eq. dabar uses the learnable f_proj, so it cannot be precomputed here).

A horizontal flip (augmentation) mirrors the world about the robot's x-z plane: both lens images and
the mask flip, yaw rates change sign, and ``flipped`` tells the module to mirror a fixed camera's
principal point, so geometry and images stay consistent.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from depth360.data.io import (
    DataError,
    VelocityTable,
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
    read_velocities,
    split_message,
)
from depth360.data.resumable import sample_key
from depth360.data.transforms import lens_stack, range_per_z
from depth360.geometry import CameraRig, integrate_trajectory, invert_se2, se2_to_matrix


@dataclass
class Sequence:
    name: str
    root: Path
    frames: list[Path]
    velocities: VelocityTable
    mask: np.ndarray  # (H, W) bool for the stored size
    usable: np.ndarray  # (N,) bool frames that can be a target
    bad: np.ndarray | None = None  # (N,) bool frames whose files failed verification (skip mode)


def _step_poses(table: VelocityTable, start: int, stop: int) -> torch.Tensor:
    """Planar pose of frame ``stop`` in frame ``start`` (indices into the sequence)."""
    lo, hi = min(start, stop), max(start, stop)
    if lo == hi:
        return torch.zeros(3, dtype=torch.float64)
    v = torch.from_numpy(table.v[lo:hi]).unsqueeze(0)
    w = torch.from_numpy(table.omega[lo:hi]).unsqueeze(0)
    dt = torch.from_numpy(np.diff(table.time[lo : hi + 1])).unsqueeze(0)
    end = integrate_trajectory(v, w, dt)[0, -1]
    return end if stop > start else invert_se2(end)


def header_rig(root: Path, header: dict) -> CameraRig:
    """The camera rig of a ``dataset.yaml`` (field ``rig``; the simulator's rig where absent)."""
    rig_cfg = header.get("rig") or {}
    where = Path(root) / "dataset.yaml"
    if not isinstance(rig_cfg, dict):
        raise DataError(
            f"{where}: field 'rig' must be a mapping {{h_cam, l_cam, back_offset}}, got {rig_cfg!r}"
        )
    values = {}
    for key, default in (("h_cam", 0.57), ("l_cam", 0.12)):
        try:
            values[key] = float(rig_cfg.get(key, default))
        except (TypeError, ValueError):
            raise DataError(
                f"{where}: field 'rig.{key}' must be a number (metres), got {rig_cfg[key]!r}"
            ) from None
    back = rig_cfg.get("back_offset", (0.0, 0.0, 0.0))
    try:
        back = tuple(float(x) for x in back)
        assert len(back) == 3
    except (TypeError, ValueError, AssertionError):
        raise DataError(
            f"{where}: field 'rig.back_offset' must be 3 numbers (metres), got {back!r}"
        ) from None
    return CameraRig(h_cam=values["h_cam"], l_cam=values["l_cam"], back_offset=back)


class GSSequenceDataset(Dataset):
    """Frames of GS-style sequences.

    Args:
        root: dataset folder (``format: depth360-gs``).
        split: ``train`` / ``val`` / ``test`` (``splits/<split>.txt``).
        lens_size: ``(h, w)`` each lens image is resized to.
        mode: ``train`` (A + a random source B, velocities, footprint) or ``eval`` (A with GT depth and
            floor mask for evaluation; GT depth is read only in this mode).
        n_g: sources within +-n_g steps.
        source_frames: ``random`` (the paper: one source drawn within +-n_g) or ``both`` (one drawn
            before and one after the target, as monodepth2's -1/+1: J_bimg's per-pixel min then also
            picks the source in which a target pixel is not occluded).
        m_r: footprint steps +-m_r.
        flip_prob: probability of the horizontal-flip augmentation (train mode).
        on_error: ``raise`` (default) or ``skip``: bad frames are dropped and counted in ``skipped``.
        rig: camera rig; defaults to the dataset header's ``rig``.
    """

    N_LENSES = 2

    def __init__(
        self,
        root: str | Path,
        split: str,
        lens_size: tuple[int, int] = (128, 128),
        *,
        mode: str = "train",
        n_g: int = 5,
        m_r: int = 5,
        flip_prob: float = 0.0,
        on_error: str = "raise",
        rig: CameraRig | None = None,
        source_frames: str = "random",
    ) -> None:
        if mode not in ("train", "eval"):
            raise ValueError(f"mode: expected 'train' or 'eval', got {mode!r}")
        if source_frames not in ("random", "both"):
            raise ValueError(f"source_frames: expected 'random' or 'both', got {source_frames!r}")
        self.source_frames = source_frames
        if on_error not in ("raise", "skip"):
            raise ValueError(f"on_error: expected 'raise' or 'skip', got {on_error!r}")
        if n_g < 1 or m_r < 0:
            raise ValueError(f"n_g, m_r: expected n_g >= 1 and m_r >= 0, got {n_g}, {m_r}")
        self.root = Path(root)
        self.header = read_dataset_header(self.root, "depth360-gs")
        self.image_size = (
            int(self.header.get("image_height", 128)),
            int(self.header.get("image_width", 256)),
        )
        self.lens_size = (int(lens_size[0]), int(lens_size[1]))
        self.mode, self.n_g, self.m_r, self.flip_prob = mode, n_g, m_r, flip_prob
        self.skip = on_error == "skip"
        self.rig = rig or header_rig(self.root, self.header)
        self.skipped: list[str] = []
        root_mask = self.root / "mask.png"
        default_mask = read_mask(root_mask, self.image_size) if root_mask.is_file() else None
        self.sequences: list[Sequence] = []
        # Every file this split reads is verified here, and every problem is reported at once.
        problems: list[tuple[object, str]] = []  # fatal: sequences that cannot be read
        frame_problems: list[tuple[object, str]] = []  # fatal unless skip mode drops the frames
        for name in read_split(self.root, split):
            try:
                seq = self._load_sequence(name, default_mask)
            except DataError as exc:
                problems.append(split_message(exc))
                continue
            frame_problems += self._verify(seq)
            self.sequences.append(seq)
        if not self.skip:
            problems += frame_problems
        if problems:
            raise problems_error(f"{self.root} (split '{split}')", problems)
        self.index = [(s, int(i)) for s, seq in enumerate(self.sequences) for i in np.flatnonzero(seq.usable)]
        if not self.index:
            raise DataError(f"{self.root}: split '{split}' has no usable frames")
        # The true camera, where known: the dataset's, else its first sequence's (one rig per dataset).
        self.camera = read_camera_json(self.root / "camera.json") or read_camera_json(
            self.sequences[0].root / "camera.json"
        )
        # GT range (distance along the ray) where the true lens is known: the headline fisheye metric.
        self.range_per_z = range_per_z(self.camera, self.image_size, self.N_LENSES)

    def _load_sequence(self, name: str, default_mask: np.ndarray | None) -> Sequence:
        seq_root = self.root / name
        if not seq_root.is_dir():
            raise DataError(f"{seq_root}: sequence listed in the split is missing")
        frames = list_frames(seq_root / "images")
        if not frames:
            raise DataError(f"{seq_root / 'images'}: no frames")
        indices = [int(p.stem) for p in frames]
        if self.mode == "train":
            table = read_velocities(seq_root / "velocities.csv", indices, skip_bad=self.skip)
        else:
            n = len(indices)
            table = VelocityTable(np.asarray(indices), np.arange(n, dtype=float), np.zeros(n), np.zeros(n))
        mask_path = seq_root / "mask.png"
        if mask_path.is_file():
            mask = read_mask(mask_path, self.image_size)
        elif default_mask is not None:
            mask = default_mask
        else:
            raise DataError(f"{mask_path}: missing mask (and no mask.png at the dataset root {self.root})")
        reasons = table.bad_reasons or tuple(f"invalid row for frame {f}" for f in table.bad_rows)
        for why in reasons:
            self.skipped.append(f"{seq_root / 'velocities.csv'}: {why}")
        if self.mode == "eval":
            depth_dir = seq_root / "depth"
            if not depth_dir.is_dir():
                raise DataError(f"{depth_dir}: evaluation needs GT depth (depth/<frame>.png or .npy)")
            usable = np.ones(len(frames), dtype=bool)
        else:
            # A target needs its own velocity row and a source whose steps in between are all known.
            known = np.isfinite(table.time)
            usable = np.zeros(len(frames), dtype=bool)
            for pos in np.flatnonzero(known):
                usable[pos] = any(
                    known[min(pos, pos + k) : max(pos, pos + k) + 1].all()
                    for k in range(-self.n_g, self.n_g + 1)
                    if k and 0 <= pos + k < len(frames)
                )
        return Sequence(name, seq_root, frames, table, mask, usable)

    def _verify(self, seq: Sequence) -> list[tuple[object, str]]:
        """Check every file of ``seq`` this dataset reads (images; GT depth and floor in eval mode).

        Without decoding: existence, signature, truncation and size (:func:`image_problem`). In skip
        mode a bad frame stops being a target or a source and is listed in ``skipped``.
        """
        problems: list[tuple[object, str]] = []
        bad = np.zeros(len(seq.frames), dtype=bool)
        for pos, frame in enumerate(seq.frames):
            why = image_problem(frame, self.image_size)
            if why is None and self.mode == "eval":
                depth = seq.root / "depth" / f"{frame.stem}.png"
                if not depth.is_file() and depth.with_suffix(".npy").is_file():
                    depth = depth.with_suffix(".npy")
                why = depth_problem(depth, self.image_size)
                frame_of = depth
                floor = seq.root / "floor" / f"{frame.stem}.png"
                if why is None and floor.is_file():
                    why, frame_of = image_problem(floor, self.image_size, "floor mask"), floor
            else:
                frame_of = frame
            if why is not None:
                bad[pos] = True
                problems.append((frame_of, why))
                if self.skip:
                    self.skipped.append(f"{frame_of}: {why}")
        if self.skip and bad.any():
            seq.bad = bad
            seq.usable &= ~bad
            if self.mode == "train":  # a target also needs a usable source
                for pos in np.flatnonzero(seq.usable):
                    seq.usable[pos] = bool(self._sources(seq, int(pos)))
        return problems

    def __len__(self) -> int:
        return len(self.index)

    # ------------------------------------------------------------------ reading
    def _image(self, seq: Sequence, pos: int, flip: bool) -> torch.Tensor:
        return lens_stack(
            read_image(seq.frames[pos], self.image_size), self.N_LENSES, self.lens_size, "image", flip
        )

    def _mask(self, seq: Sequence, flip: bool) -> torch.Tensor:
        return lens_stack(seq.mask, self.N_LENSES, self.lens_size, "mask", flip)

    def _eval_extras(self, seq: Sequence, pos: int) -> dict[str, torch.Tensor]:
        stem = seq.frames[pos].stem
        depth_path = seq.root / "depth" / f"{stem}.png"
        if not depth_path.is_file():
            depth_path = depth_path.with_suffix(".npy")
        depth = read_depth(depth_path, self.image_size)
        out = {"depth": lens_stack(depth, self.N_LENSES, self.lens_size, "depth")}
        if self.range_per_z is not None:
            out["range"] = lens_stack(depth * self.range_per_z, self.N_LENSES, self.lens_size, "depth")
        floor_path = seq.root / "floor" / f"{stem}.png"
        if floor_path.is_file():
            out["floor"] = lens_stack(
                read_mask(floor_path, self.image_size), self.N_LENSES, self.lens_size, "depth"
            )
        else:
            out["floor"] = torch.zeros(self.N_LENSES, 1, *self.lens_size, dtype=torch.bool)
        return out

    def _sources(self, seq: Sequence, pos: int) -> list[int]:
        n = len(seq.frames)
        cands = [pos + k for k in range(-self.n_g, self.n_g + 1) if k and 0 <= pos + k < n]
        return [c for c in cands if self._steps_ok(seq, pos, c) and (seq.bad is None or not seq.bad[c])]

    @staticmethod
    def _steps_ok(seq: Sequence, a: int, b: int) -> bool:
        lo, hi = min(a, b), max(a, b)
        return bool(np.isfinite(seq.velocities.time[lo : hi + 1]).all())

    def _train_item(self, seq: Sequence, pos: int, gen: torch.Generator | None = None) -> dict:
        flip = self.flip_prob > 0 and bool(torch.rand((), generator=gen) < self.flip_prob)
        cands = self._sources(seq, pos)
        if not cands:
            raise DataError(
                f"{seq.root}: frame {seq.frames[pos].stem} has no source frame within +-{self.n_g}"
            )
        if self.source_frames == "random":
            srcs = [cands[int(torch.randint(len(cands), (), generator=gen))]]
        else:  # one before and one after the target (a sequence end: both from the side that exists)
            before, after = [c for c in cands if c < pos], [c for c in cands if c > pos]
            sides = [before or after, after or before]
            srcs = [side[int(torch.randint(len(side), (), generator=gen))] for side in sides]
        table = seq.velocities
        if flip:
            table = VelocityTable(table.frame, table.time, table.v, -table.omega, table.bad_rows)
        poses_b = torch.stack([_step_poses(table, pos, src) for src in srcs])
        T_ref = self.rig.camera_motion(se2_to_matrix(poses_b)).float()
        steps = range(-self.m_r, self.m_r + 1)
        foot, foot_valid = [], []
        for k in steps:
            j = pos + k
            ok = 0 <= j < len(seq.frames) and self._steps_ok(seq, pos, j)
            foot.append(_step_poses(table, pos, j) if ok else torch.zeros(3, dtype=torch.float64))
            foot_valid.append(ok)
        return {
            "target": self._image(seq, pos, flip),
            "sources": torch.stack([self._image(seq, src, flip) for src in srcs]),
            "mask": self._mask(seq, flip),
            "source_offsets": torch.tensor([src - pos for src in srcs]),
            "T_ref": T_ref,
            "footprint_poses": torch.stack(foot).float(),
            "footprint_valid": torch.tensor(foot_valid),
            "flipped": torch.tensor(flip),
        }

    def _load(self, i: int, gen: torch.Generator | None = None) -> dict:
        s, pos = self.index[i]
        seq = self.sequences[s]
        if self.mode == "train":
            return self._train_item(seq, pos, gen)
        return {
            "target": self._image(seq, pos, False),
            "mask": self._mask(seq, False),
            **self._eval_extras(seq, pos),
        }

    def __getitem__(self, key: int | tuple[int, int]) -> dict:
        # ``(i, seed)``: the source and flip are drawn from a generator seeded with ``seed``
        # (resumable training, depth360.data.resumable); a plain ``i`` draws from the global RNG.
        i, gen = sample_key(key)
        return load_or_skip(lambda j: self._load(j, gen), i, len(self.index), self.skip, self.root)
