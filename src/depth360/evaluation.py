"""Evaluation of a :class:`~depth360.module.Depth360Module`: metric groups, the views of each batch,
the reference rows, ATE over snippets, and the final metric dictionary.

The module's validation and test hooks call these; :func:`run_test` runs a test and returns the
metrics (``test/<set>[/<view>]/<metric>[_ms]``), what ``train.py`` and ``eval.py`` report.

Depth views of every evaluation set (:data:`~depth360.config.EVAL_VIEWS`): ``main`` (range where GT
range exists - the headline on fisheye data - else Z), ``z80`` (Z-depth of rays within
``z_max_angle_deg`` of the axis), ``z`` (Z over the whole image circle: the paper's metric,
secondary), ``floor`` (main, floor pixels). Test tables add the reference rows
(:data:`~depth360.config.REFERENCE_VIEWS`, :func:`reference_views`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Literal

import torch
import torch.nn.functional as F
from torch import nn

from depth360.cameras.lenses import lenses_from_camera_json
from depth360.config import EVAL_VIEWS, LENS_NAMES, REFERENCE_VIEWS, EvalConfig
from depth360.contracts import DepthEvalBatch, EvalData, EvalSet, PoseEvalBatch
from depth360.geometry.transforms import invert_transform
from depth360.metrics import ATEMetric, DepthMetrics, MeanCamera, camera_errors, masked_median

if TYPE_CHECKING:
    import lightning as L

    from depth360.module import Depth360Module

#: ``(prediction, GT, mask)`` of one view.
View = tuple[torch.Tensor, torch.Tensor, torch.Tensor]


def eval_sets_of(datamodule: object | None, stage: Literal["val", "test"]) -> list[EvalSet]:
    """The evaluation sets of a data module (:class:`~depth360.contracts.EvalData`); without a data
    module (loaders passed to the trainer directly) one depth set named ``sim``."""
    if datamodule is None:
        return [EvalSet("sim", None)]
    if not isinstance(datamodule, EvalData):
        raise TypeError(
            f"data: {type(datamodule).__name__} has no eval_sets(stage); a data module must list its "
            "evaluation sets (depth360.contracts.EvalData)"
        )
    return datamodule.eval_sets(stage)


def make_metrics(
    sets: Sequence[EvalSet],
    stage: str,
    cfg: EvalConfig,
    *,
    n_lenses: int,
    camera_vector_size: int | None,
) -> nn.ModuleDict:
    """One metric group per evaluation set: ATE for a ``pose`` set, else every depth view (and the
    reference views at test) without and with median scaling, and the mean camera (of cameras with
    ``camera_vector_size`` parameters; None: no camera errors)."""
    metrics = nn.ModuleDict()
    for s in sets:
        group = nn.ModuleDict()
        if s.kind == "pose":
            group["ate"] = ATEMetric()
            metrics[s.name] = group
            continue
        views = EVAL_VIEWS + (REFERENCE_VIEWS if cfg.reference_rows and stage == "test" else ())
        for view in views:
            for ms in cfg.median_scaling:
                group[f"{view}__{'ms' if ms else 'raw'}"] = DepthMetrics(
                    median_scaling=ms, min_depth=cfg.min_depth, max_depth=cfg.max_depth
                )
        if camera_vector_size is not None:
            group["camera"] = MeanCamera(n_lenses, camera_vector_size)
        metrics[s.name] = group
    return metrics


def snippet_positions(
    predict_pose: Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor], snippet: torch.Tensor
) -> torch.Tensor:
    """Camera positions of a frame snippet, chained from consecutive pose predictions.

    Args:
        predict_pose: ``(target, source, offset) -> T`` (points target -> source), e.g.
            :meth:`Depth360Module.predict_pose`.
        snippet: ``(B, F, L, 3, h, w)`` consecutive frames.

    Returns:
        ``(B, F, 3)`` positions of each frame's (front) camera in the first frame's camera frame.
    """
    pose = torch.eye(4, device=snippet.device).expand(snippet.shape[0], 4, 4)
    xyz = [pose[:, :3, 3]]
    forward = torch.ones(snippet.shape[0], device=snippet.device)
    for k in range(1, snippet.shape[1]):
        T = predict_pose(snippet[:, k - 1], snippet[:, k], forward)  # points k-1 -> k
        pose = pose @ invert_transform(T)  # camera k in frame 0
        xyz.append(pose[:, :3, 3])
    return torch.stack(xyz, 1)


def _at_gt_size(
    pred_z: torch.Tensor, pred_per_z: torch.Tensor, size: Sequence[int]
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Range, Z and range / Z upsampled to the GT's resolution (KITTI: full size); depth is
    resampled as disparity (monodepth2)."""
    b, n = pred_z.shape[:2]

    def up(x: torch.Tensor, inverse: bool) -> torch.Tensor:
        x = x.flatten(0, 1)
        x = 1.0 / x if inverse else x
        x = F.interpolate(x, tuple(size), mode="bilinear", align_corners=False)
        return (1.0 / x if inverse else x).view(b, n, 1, *size)

    pred_per_z = up(pred_per_z, False)
    pred_z = up(pred_z, True)
    return pred_z * pred_per_z, pred_z, pred_per_z


def update_metrics(
    model: Depth360Module, batch: DepthEvalBatch | PoseEvalBatch, group: nn.ModuleDict
) -> None:
    """Feed one evaluation batch to the metric group of its set."""
    if "snippet" in batch:  # pose evaluation (KITTI odometry): ATE over frame snippets
        gt = batch["gt_poses"]  # (B, F, 4, 4) camera-to-world
        local = invert_transform(gt[:, 0]).unsqueeze(1) @ gt
        group["ate"].update(snippet_positions(model.predict_pose, batch["snippet"]), local[..., :3, 3])
        return
    images = batch["image"] if "image" in batch else batch["target"]
    pred_range, pred_z, pred_per_z, cameras = model.predict_eval_views(images, batch.get("intrinsics"))
    gt_z, mask = batch["depth"], batch["mask"] & (batch["depth"] > 0)
    if "eval_mask" in batch:  # e.g. KITTI's Garg crop
        mask = mask & batch["eval_mask"]
    if gt_z.shape[-2:] != pred_z.shape[-2:]:  # evaluate at the GT's resolution (KITTI: full size)
        pred_range, pred_z, pred_per_z = _at_gt_size(pred_z, pred_per_z, gt_z.shape[-2:])
    gt_range = batch.get("range")
    floor = batch.get("floor")
    b = pred_z.shape[0]
    views: dict[str, View] = {}
    geometry = gt_geometry(gt_z, gt_range, mask, model.eval_cfg.z_max_angle_deg)
    if gt_range is not None:
        # The headline on fisheye data is range; Z is reported beside it near the axis only.
        range_mask, _, near_axis = geometry
        views["main"] = (pred_range, gt_range, range_mask)
        views["z80"] = (pred_z, gt_z, near_axis)  # type: ignore[assignment]
        views["z"] = (pred_z, gt_z, mask)
    else:
        views["main"] = (pred_z, gt_z, mask)
    if floor is not None:
        pred, gt, m = views["main"]
        views["floor"] = (pred, gt, m & floor)
    if any(k.startswith("oracle") for k in group):
        views.update(
            reference_views(gt_z, gt_range, geometry, model.depth_output, model.min_depth, model.max_depth)
        )
    for tag, metric in group.items():
        view = tag.split("__")[0]
        if view in views:
            pred, gt, m = views[view]
            metric.update(pred.reshape(b, -1), gt.reshape(b, -1), m.reshape(b, -1))
    if "camera" in group:
        group["camera"].update(cameras)


def gt_geometry(
    gt_z: torch.Tensor, gt_range: torch.Tensor | None, mask: torch.Tensor, z_max_angle_deg: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """Valid GT pixels, ``cos`` of each GT ray (Z / range; 1 without GT range) and the pixels within
    ``z_max_angle_deg`` of the axis (None without GT range)."""
    if gt_range is None:
        return mask, torch.ones_like(gt_z), None
    valid = mask & (gt_range > 0)
    cos_gt = torch.where(valid, gt_z / gt_range.clamp_min(1e-12), torch.zeros_like(gt_z))
    return valid, cos_gt, valid & (cos_gt >= math.cos(math.radians(z_max_angle_deg)))


def reference_views(
    gt_z: torch.Tensor,
    gt_range: torch.Tensor | None,
    geometry: tuple[torch.Tensor, torch.Tensor, torch.Tensor | None],
    depth_output: str,
    min_depth: float,
    max_depth: float,
) -> dict[str, View]:
    """The reference rows of every table, through the same metric path as the model's:

    * ``oracle``: the GT in the network's output (``depth_output``), clamped to the network's
      ``[min_depth, max_depth]``, seen through the true lens - what a perfect network can score;
    * ``constant``: each image's median GT (network output) everywhere, through the true lens.

    Each gives the ``main`` view (range where GT range exists, else Z) and ``z80``.
    """
    b = gt_z.shape[0]
    valid, cos_gt, near_axis = geometry
    native = gt_range if (depth_output == "range" and gt_range is not None) else gt_z
    flat, flat_mask = native.reshape(b, -1), valid.reshape(b, -1)
    median = masked_median(flat.double(), flat_mask).to(native.dtype).view(b, *[1] * (native.dim() - 1))
    out: dict[str, View] = {}
    for name, pred in (
        ("oracle", native.clamp(min_depth, max_depth)),
        ("constant", median.expand_as(native).clamp(min_depth, max_depth)),
    ):
        if native is gt_z:  # Z output: range = Z / cos
            p_z, p_range = pred, pred / cos_gt.clamp_min(1e-12)
        else:  # range output: Z = range * cos
            p_range, p_z = pred, pred * cos_gt
        if gt_range is not None:
            out[name] = (p_range, gt_range, valid)
            out[f"{name}_z80"] = (p_z, gt_z, near_axis)  # type: ignore[assignment]
        else:
            out[name] = (p_z, gt_z, valid)
    return out


def compute_metrics(
    stage: str, metrics: nn.ModuleDict, lenses: Sequence | None = None, camera_error_size: int = 256
) -> dict[str, float]:
    """The metrics of every group (``{stage}/{set}[/{view}]/{metric}[_ms]``), then reset them.

    ``lenses``: per set, the true lenses (or None), for the camera errors of the mean camera.
    """
    out: dict[str, float] = {}
    for i, (name, group) in enumerate(metrics.items()):
        for tag, metric in group.items():
            if tag == "camera":
                continue
            if tag == "ate":
                for k, v in metric.compute().items():
                    out[f"{stage}/{name}/{k}"] = float(v)
                metric.reset()
                continue
            if float(metric.count) == 0 and not torch.distributed.is_initialized():
                continue
            values = metric.compute()
            view, kind = tag.split("__")
            prefix = f"{stage}/{name}" + ("" if view == "main" else "/" + view.replace("_", "/"))
            suffix = "_ms" if kind == "ms" else ""
            for k, v in values.items():
                out[f"{prefix}/{k}{suffix}"] = float(v)
            metric.reset()
        if "camera" in group:
            cams = group["camera"].compute()
            group["camera"].reset()
            true = lenses[i] if lenses else None
            if true:
                for lens_name, cam, lens in zip(LENS_NAMES, cams, true):
                    for k, v in camera_errors(cam, lens, camera_error_size).items():
                        out[f"{stage}/{name}/camera/{lens_name}/{k}"] = v
    return out


def true_lenses(sets: Sequence[EvalSet], n_lenses: int) -> list:
    """Per set, its true lenses from its camera (``camera.json``), or None."""
    return [lenses_from_camera_json(s.camera, n_lenses) for s in sets]


class EvaluationHooks:
    """The validation and test hooks of :class:`~depth360.module.Depth360Module` (a mixin): one metric
    group per evaluation set of the data module, fed by :func:`update_metrics`, logged and kept as
    ``test_results`` at the end of a test."""

    def predict_eval(self, images: torch.Tensor, intrinsics: torch.Tensor | None = None) -> tuple:
        """Z-depth ``(B, L, 1, h, w)`` and cameras of ``(B, L, 3, h, w)`` images (no augmentation)."""
        _, z, _, cameras = self.predict_eval_views(images, intrinsics)  # type: ignore[attr-defined]
        return z, cameras

    def snippet_positions(self, snippet: torch.Tensor) -> torch.Tensor:
        """``(B, F, 3)`` camera positions of a ``(B, F, L, 3, h, w)`` snippet (:func:`snippet_positions`)."""
        return snippet_positions(self.predict_pose, snippet)  # type: ignore[attr-defined]

    def _metrics(self, sets: list[EvalSet], stage: str) -> nn.ModuleDict:
        kw = {"n_lenses": self.n_lenses, "camera_vector_size": self.camera.vector_size}  # type: ignore[attr-defined]
        return make_metrics(sets, stage, self.eval_cfg, **kw).to(self.device)  # type: ignore[attr-defined]

    def on_validation_start(self) -> None:
        self._val_sets = eval_sets_of(self.trainer.datamodule, "val")  # type: ignore[attr-defined]
        self.val_metrics = self._metrics(self._val_sets, "val")
        # The learned lens's error is logged at every validation: its training curve.
        self._val_lenses = true_lenses(self._val_sets, self.n_lenses)  # type: ignore[attr-defined]

    def on_test_start(self) -> None:
        self._test_sets = eval_sets_of(self.trainer.datamodule, "test")  # type: ignore[attr-defined]
        self.test_metrics = self._metrics(self._test_sets, "test")
        self._test_lenses = true_lenses(self._test_sets, self.n_lenses)  # type: ignore[attr-defined]

    def validation_step(self, batch: dict, batch_idx: int, dataloader_idx: int = 0) -> None:
        update_metrics(self, batch, self.val_metrics[self._val_sets[dataloader_idx].name])  # type: ignore[arg-type]

    def test_step(self, batch: dict, batch_idx: int, dataloader_idx: int = 0) -> None:
        update_metrics(self, batch, self.test_metrics[self._test_sets[dataloader_idx].name])  # type: ignore[arg-type]

    def _log_metrics(
        self, stage: str, metrics: nn.ModuleDict, lenses: list | None = None
    ) -> dict[str, float]:
        out = compute_metrics(stage, metrics, lenses, self.eval_cfg.camera_error_size)  # type: ignore[attr-defined]
        if out:
            self.log_dict(out, sync_dist=False)  # type: ignore[attr-defined]
        return out

    def on_validation_epoch_end(self) -> None:
        self._log_metrics("val", self.val_metrics, self._val_lenses)

    def on_test_epoch_end(self) -> None:
        self.test_results = self._log_metrics("test", self.test_metrics, self._test_lenses)


def run_test(
    trainer: L.Trainer,
    model: Depth360Module,
    datamodule: object | None = None,
    ckpt_path: str | None = None,
    **kwargs,
) -> dict[str, float]:
    """Test ``model`` and return its metrics (``test/<set>[/<view>]/<metric>[_ms]``)."""
    trainer.test(model, datamodule=datamodule, ckpt_path=ckpt_path, **kwargs)
    return dict(model.test_results)


__all__ = [
    "EvaluationHooks",
    "compute_metrics",
    "eval_sets_of",
    "gt_geometry",
    "make_metrics",
    "reference_views",
    "run_test",
    "snippet_positions",
    "true_lenses",
    "update_metrics",
]
