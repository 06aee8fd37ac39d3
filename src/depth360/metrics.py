"""Evaluation metrics (torchmetrics, so they aggregate correctly across DDP processes).

Depth metrics follow the self-supervised literature (monodepth2's ``compute_errors``): per image,
over the valid GT pixels, then averaged over images. ``median_scaling`` multiplies each prediction by
``median(gt) / median(pred)`` of its image first (the paper's † rows). A spherical image counts as
one image (both lenses' pixels together, one scale).

:class:`MeanCamera` accumulates the predicted camera parameters of a test set, so the learned lens
can be compared with the true one (ray-angle error over the image circle, docs/design.md §6).
"""

from __future__ import annotations

import math

import torch
from torchmetrics import Metric

from depth360.cameras import Lens, ray_angle_error

DEPTH_METRICS = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")


def masked_median(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Per-row median of ``x (N, P)`` over ``mask`` - numpy's (the mean of the two middle values for
    an even count, as monodepth2's ``np.median``; torch's median takes the lower one)."""
    n = mask.sum(1)
    v = torch.where(mask, x, torch.full_like(x, math.inf)).sort(dim=1).values
    lo = ((n - 1).clamp_min(0) // 2).unsqueeze(1)
    hi = (n // 2).clamp_max(x.shape[1] - 1).unsqueeze(1)
    return 0.5 * (v.gather(1, lo) + v.gather(1, hi)).squeeze(1)


def per_image_depth_errors(
    pred: torch.Tensor,
    gt: torch.Tensor,
    mask: torch.Tensor,
    *,
    median_scaling: bool = False,
    clamp: tuple[float, float] | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Standard depth errors of each image.

    Args:
        pred, gt: ``(N, P)`` depths (flattened pixels of each image).
        mask: ``(N, P)`` bool valid GT pixels.
        median_scaling: scale each prediction by ``median(gt) / median(pred)`` first.
        clamp: clamp predictions to ``(min, max)`` after scaling (monodepth2's protocol).

    Returns:
        errors ``(N, 7)`` in :data:`DEPTH_METRICS` order and ``(N,)`` bool: the image has GT.
    """
    pred = pred.to(torch.float64)
    gt = gt.to(torch.float64)
    has = mask.any(dim=1)
    if median_scaling:
        ratio = masked_median(gt, mask) / masked_median(pred, mask)
        pred = pred * torch.where(has, ratio, torch.ones_like(ratio)).unsqueeze(1)
    if clamp is not None:
        pred = pred.clamp(*clamp)
    m = mask.to(torch.float64)
    n = m.sum(1).clamp_min(1)
    safe_gt = torch.where(mask, gt, torch.ones_like(gt))
    safe_pred = torch.where(mask, pred, torch.ones_like(pred))
    thresh = torch.maximum(safe_gt / safe_pred, safe_pred / safe_gt)
    diff = safe_gt - safe_pred
    errors = torch.stack(
        [
            ((diff.abs() / safe_gt) * m).sum(1) / n,
            ((diff.square() / safe_gt) * m).sum(1) / n,
            torch.sqrt((diff.square() * m).sum(1) / n),
            torch.sqrt(((torch.log(safe_gt) - torch.log(safe_pred)).square() * m).sum(1) / n),
            ((thresh < 1.25).double() * m).sum(1) / n,
            ((thresh < 1.25**2).double() * m).sum(1) / n,
            ((thresh < 1.25**3).double() * m).sum(1) / n,
        ],
        dim=1,
    )
    return errors, has


class DepthMetrics(Metric):
    """Mean over images of the standard depth errors.

    Args:
        median_scaling: scale each prediction by the ratio of medians first.
        min_depth, max_depth: GT pixels outside (min, max) are ignored; predictions are clamped to it.
    """

    full_state_update = False
    higher_is_better = False

    def __init__(
        self, *, median_scaling: bool = False, min_depth: float = 1e-3, max_depth: float = 80.0
    ) -> None:
        super().__init__()
        self.median_scaling = median_scaling
        self.min_depth, self.max_depth = min_depth, max_depth
        self.add_state(
            "sums", default=torch.zeros(len(DEPTH_METRICS), dtype=torch.float64), dist_reduce_fx="sum"
        )
        self.add_state("count", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, pred: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor) -> None:  # type: ignore[override]
        """``pred, gt (N, ...)`` depths and ``mask (N, ...)`` bool of the same shape."""
        if pred.shape != gt.shape or mask.shape != gt.shape:
            raise ValueError(
                "pred, gt, mask: expected equal shapes, "
                f"got {tuple(pred.shape)}, {tuple(gt.shape)}, {tuple(mask.shape)}"
            )
        n = pred.shape[0]
        gt = gt.reshape(n, -1)
        mask = mask.reshape(n, -1) & (gt > self.min_depth) & (gt < self.max_depth)
        errors, has = per_image_depth_errors(
            pred.reshape(n, -1),
            gt,
            mask,
            median_scaling=self.median_scaling,
            clamp=(self.min_depth, self.max_depth),
        )
        self.sums += errors[has].sum(0)
        self.count += has.sum()

    def compute(self) -> dict[str, torch.Tensor]:
        mean = self.sums / self.count.clamp_min(1)
        return {name: mean[i] for i, name in enumerate(DEPTH_METRICS)}


class MeanCamera(Metric):
    """Mean camera per lens over a test set: the mean of each camera's ``to_vector()`` (axisymmetric
    ``b, h, r, o``; a parametric model's intrinsics), rebuilt as a camera of the same model."""

    full_state_update = False

    def __init__(self, n_lenses: int, size: int) -> None:
        super().__init__()
        self.n_lenses, self.size = n_lenses, size
        self.add_state(
            "sums", default=torch.zeros(n_lenses * size, dtype=torch.float64), dist_reduce_fx="sum"
        )
        self.add_state("count", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self._like: list = []

    def update(self, cameras: list) -> None:  # type: ignore[override]
        """One camera batch per lens (same batch size)."""
        vectors = [c.to_vector().to(torch.float64) for c in cameras]
        if any(v.shape[1] != self.size for v in vectors):
            raise ValueError(
                f"cameras: expected parameter vectors of length {self.size}, "
                f"got {[v.shape[1] for v in vectors]}"
            )
        flat = torch.cat(vectors, dim=1)  # (B, L * P)
        self.sums += flat.sum(0)
        self.count += flat.shape[0]
        self._like = list(cameras)

    def compute(self) -> list:
        if not self._like:
            raise RuntimeError("MeanCamera: no camera seen (update was never called)")
        mean = (self.sums / self.count.clamp_min(1)).view(self.n_lenses, -1)
        return [like.from_vector(row[None]) for like, row in zip(self._like, mean)]


def snippet_ate(pred_xyz: torch.Tensor, gt_xyz: torch.Tensor) -> torch.Tensor:
    """Absolute trajectory error of pose snippets (SfMLearner / monodepth2 protocol).

    The first positions are aligned, then one least-squares scale per snippet is applied.

    Args:
        pred_xyz, gt_xyz: ``(N, F, 3)`` camera positions of each snippet's frames in its first frame.

    Returns:
        ``(N,)`` ``sqrt(sum_f |e_f|^2) / F`` of each snippet (the published protocol's normalisation).
    """
    if pred_xyz.shape != gt_xyz.shape or pred_xyz.dim() != 3 or pred_xyz.shape[-1] != 3:
        raise ValueError(
            "pred_xyz, gt_xyz: expected equal shapes (N, F, 3), "
            f"got {tuple(pred_xyz.shape)}, {tuple(gt_xyz.shape)}"
        )
    pred = pred_xyz.to(torch.float64)
    gt = gt_xyz.to(torch.float64)
    pred = pred + (gt[:, :1] - pred[:, :1])
    scale = (gt * pred).sum(dim=(1, 2)) / (pred * pred).sum(dim=(1, 2)).clamp_min(1e-12)
    err = pred * scale.view(-1, 1, 1) - gt
    # SfMLearner's compute_ate: sqrt(sum |e|^2) / F (not the RMSE's sqrt(sum / F)); kept for comparability.
    return torch.sqrt(err.square().sum(dim=(1, 2))) / gt.shape[1]


def relative_pose_errors(pred: torch.Tensor, target: torch.Tensor, up: int = 1) -> dict[str, torch.Tensor]:
    """Per-pair errors of predicted relative transforms against the reference ones.

    Args:
        pred, target: ``(B, 4, 4)`` point transforms (``T_AB``).
        up: the axis the rotation is split about (1: a lens frame's y, the robot's vertical).

    Returns:
        ``(B,)`` tensors: ``rotation_deg`` (angle of ``R_pred R_target^T``), ``yaw_deg`` / ``tilt_deg`` (its
        axis-angle vector's component about ``up`` / across it), ``target_yaw_deg`` (the reference's
        signed rotation about ``up``), ``translation_m`` (``|t_pred - t_target|``) and
        ``translation_ratio`` (``|t_pred| / |t_target|``, NaN where the reference does not move).
    """
    if pred.shape != target.shape or pred.dim() != 3 or pred.shape[-2:] != (4, 4):
        raise ValueError(
            f"pred, target: expected equal shapes (B, 4, 4), got {tuple(pred.shape)}, {tuple(target.shape)}"
        )
    from kornia.geometry.conversions import rotation_matrix_to_axis_angle

    pred, target = pred.to(torch.float64), target.to(torch.float64)
    err = rotation_matrix_to_axis_angle(pred[:, :3, :3] @ target[:, :3, :3].transpose(1, 2))
    across = [k for k in range(3) if k != up]
    deg = 180.0 / math.pi
    t_pred, t_ref = pred[:, :3, 3], target[:, :3, 3]
    ref_norm = t_ref.norm(dim=1)
    return {
        "rotation_deg": err.norm(dim=1) * deg,
        "yaw_deg": err[:, up].abs() * deg,
        "tilt_deg": err[:, across].norm(dim=1) * deg,
        "target_yaw_deg": rotation_matrix_to_axis_angle(target[:, :3, :3])[:, up] * deg,
        "translation_m": (t_pred - t_ref).norm(dim=1),
        "translation_ratio": torch.where(ref_norm > 1e-9, t_pred.norm(dim=1) / ref_norm, math.nan),
    }


class ATEMetric(Metric):
    """Mean and standard deviation of the snippet ATE over a test sequence."""

    full_state_update = False
    higher_is_better = False

    def __init__(self) -> None:
        super().__init__()
        self.add_state("total", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("total_sq", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", default=torch.zeros((), dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, pred_xyz: torch.Tensor, gt_xyz: torch.Tensor) -> None:  # type: ignore[override]
        ate = snippet_ate(pred_xyz, gt_xyz)
        self.total += ate.sum()
        self.total_sq += ate.square().sum()
        self.count += ate.numel()

    def compute(self) -> dict[str, torch.Tensor]:
        n = self.count.clamp_min(1)
        mean = self.total / n
        std = torch.sqrt((self.total_sq / n - mean.square()).clamp_min(0))
        return {"ate_mean": mean, "ate_std": std}


def camera_errors(camera, lens: Lens, size: int = 256) -> dict[str, float]:
    """Median and max ray-angle error (degrees) of ``camera`` against the true ``lens``, and the
    principal-point error: the distance between the image points of the optical axis, as a fraction of
    the image size (normalised coordinates span 2)."""
    err, mask = ray_angle_error(camera, lens, size, size)
    vals = err[mask]
    axis = torch.tensor([[[0.0, 0.0, 1.0]]], dtype=camera.dtype, device=camera.device)
    uv, _ = camera.project_points(axis.expand(camera.batch_size, 1, 3))
    true_pp = torch.tensor([lens.cx, lens.cy], dtype=uv.dtype, device=uv.device)
    pp = float(torch.linalg.vector_norm(uv[0, 0] - true_pp)) / 2.0
    return {
        "ray_err_median_deg": float(vals.median()),
        "ray_err_max_deg": float(vals.max()),
        "principal_point_err": pp,
    }


def format_table(results: dict[str, float], title: str = "test") -> str:
    """Markdown table of ``{"test/<domain>/<name>": value}`` metrics, one row per domain/variant."""
    rows: dict[str, dict[str, float]] = {}
    extra: list[str] = []
    for key, value in sorted(results.items()):
        parts = key.split("/")
        if len(parts) < 3 or parts[0] != title:
            continue
        name = parts[-1]
        base = name[:-3] if name.endswith("_ms") else name
        if base in DEPTH_METRICS and "camera" not in parts:
            row = "/".join(parts[1:-1]) + (" (median-scaled)" if name.endswith("_ms") else "")
            rows.setdefault(row, {})[base] = float(value)
        else:
            extra.append(f"| {'/'.join(parts[1:])} | {float(value):.3f} |")
    lines = ["| set | " + " | ".join(DEPTH_METRICS) + " |", "|---" * (len(DEPTH_METRICS) + 1) + "|"]
    for row, vals in rows.items():
        lines.append(
            f"| {row} | " + " | ".join(f"{vals.get(m, float('nan')):.3f}" for m in DEPTH_METRICS) + " |"
        )
    if any("/" in row for row in rows):
        lines += ["", TABLE_LEGEND]
    if extra:
        lines += ["", "| camera | value |", "|---|---|", *extra]
    return "\n".join(lines)


TABLE_LEGEND = (
    "Rows: `<set>` = range (distance along the ray: the headline on sets with the true camera; Z-depth "
    "on pinhole sets), `/z80` = Z-depth of rays within 80 deg of the axis, `/z` = Z-depth over the whole "
    "image circle (the paper's metric), `/floor` = floor pixels, `/oracle` = GT through the network's "
    "clamps and the true lens, `/constant` = each image's median GT everywhere."
)
