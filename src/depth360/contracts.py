"""What flows between the data modules and the model: the batch of each kind and the evaluation sets.

Shapes use B (samples), L (lenses: 2 for the dual fisheye, front | back; 1 for a single camera),
S (source frames), K (footprint steps), F (snippet frames) and (h, w) the lens size. Images are float
in [0, 1], masks bool. Every data module produces these and nothing else; the model reads them and
nothing else.

* :class:`RealBatch` - a target frame A and its source frames B (J_bimg, J_fcl, J_lbl, J_pose, J_sm);
* :class:`SimBatch` - simulator images with GT depth (J_depth);
* :class:`TrainBatch` - one training step: ``{"real": RealBatch, "sim": SimBatch}``, either part
  optional (the single-camera data modules give ``real`` only);
* :class:`DepthEvalBatch` / :class:`PoseEvalBatch` - one batch of a depth / pose (ATE) evaluation set;
* :class:`EvalSet` and :class:`EvalData` - the evaluation sets of a data module, one protocol for all.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Protocol, TypedDict, runtime_checkable

from torch import Tensor


class RealBatch(TypedDict, total=False):
    """A training sample of a real sequence (target A, sources B)."""

    target: Tensor  # (B, L, 3, h, w)
    sources: Tensor  # (B, S, L, 3, h, w)
    mask: Tensor  # (B, L, 1, h, w) mask M (pixels with RGB, not the robot body)
    source_offsets: Tensor  # (B, S) int64 frame offset of each source (negative: before A)
    flipped: Tensor  # (B,) bool, every image of the sample mirrored (augmentation)
    skipped: Tensor  # (B,) int64 bad samples replaced before this one (on_error=skip)
    T_ref: Tensor  # (B, S, 4, 4) reference A^f -> B^f (integrated velocities; J_pose)
    footprint_poses: Tensor  # (B, K, 3) robot poses (x, y, yaw) within +-M_r steps, in A's robot frame
    footprint_valid: Tensor  # (B, K) bool, the step is inside the sequence
    intrinsics: Tensor  # (B, L, 4) normalised (fx, fy, cx, cy) of the unmirrored images (pinhole)


class SimBatch(TypedDict, total=False):
    """A simulator sample with ground truth (J_depth)."""

    image: Tensor  # (B, L, 3, h, w)
    depth: Tensor  # (B, L, 1, h, w) GT Z-depth (0 = none)
    range: Tensor  # (B, L, 1, h, w) GT range (distance along the ray), where the true camera is known
    mask: Tensor  # (B, L, 1, h, w)
    floor: Tensor  # (B, L, 1, h, w) bool floor pixels
    flipped: Tensor  # (B,)
    skipped: Tensor  # (B,)


class TrainBatch(TypedDict, total=False):
    real: RealBatch
    sim: SimBatch


class DepthEvalBatch(TypedDict, total=False):
    """A batch of a depth evaluation set: ``image`` (simulator pairs) or ``target`` (sequences)."""

    image: Tensor  # (B, L, 3, h, w)
    target: Tensor  # (B, L, 3, h, w)
    depth: Tensor  # (B, L, 1, H, W) GT Z-depth (H, W: the GT's resolution, e.g. KITTI's full size)
    range: Tensor  # (B, L, 1, H, W) GT range where known (the headline view on fisheye data)
    mask: Tensor  # (B, L, 1, H, W)
    eval_mask: Tensor  # (B, L, 1, H, W) pixels the benchmark scores (e.g. KITTI's Garg crop)
    floor: Tensor  # (B, L, 1, H, W) floor pixels (the ``floor`` view)
    intrinsics: Tensor  # (B, L, 4)


class PoseEvalBatch(TypedDict):
    """A batch of a pose evaluation set (KITTI odometry): ATE over frame snippets."""

    snippet: Tensor  # (B, F, L, 3, h, w) consecutive frames
    gt_poses: Tensor  # (B, F, 4, 4) camera-to-world


EvalKind = Literal["depth", "pose"]


@dataclass
class EvalSet:
    """An evaluation set of a data module: name, dataset, kind (``depth`` or ``pose``), true camera
    (the ``camera.json`` dictionary with ``lenses``, where known)."""

    name: str
    dataset: Any
    kind: EvalKind = "depth"
    camera: dict | None = None


@runtime_checkable
class EvalData(Protocol):
    """What the model asks a data module about its evaluation sets (one loader per set, in order)."""

    def eval_sets(self, stage: Literal["val", "test"]) -> list[EvalSet]: ...


class EvalSetsMixin:
    """``eval_sets`` and the per-field views of ``val_sets`` / ``test_sets`` (lists of :class:`EvalSet`)."""

    val_sets: list[EvalSet]
    test_sets: list[EvalSet]

    def eval_sets(self, stage: Literal["val", "test"]) -> list[EvalSet]:
        if stage not in ("val", "test"):
            raise ValueError(f"stage: expected 'val' or 'test', got {stage!r}")
        return list(self.val_sets if stage == "val" else self.test_sets)

    def val_names(self) -> list[str]:
        return [s.name for s in self.val_sets]

    def val_kinds(self) -> list[str]:
        return [s.kind for s in self.val_sets]

    def test_names(self) -> list[str]:
        return [s.name for s in self.test_sets]

    def test_kinds(self) -> list[str]:
        return [s.kind for s in self.test_sets]

    def test_cameras(self) -> list[dict | None]:
        return [s.camera for s in self.test_sets]


__all__ = [
    "DepthEvalBatch",
    "EvalData",
    "EvalKind",
    "EvalSet",
    "EvalSetsMixin",
    "PoseEvalBatch",
    "RealBatch",
    "SimBatch",
    "TrainBatch",
]
