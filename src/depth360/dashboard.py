"""W&B dashboard panels: what a training step sees, drawn every ``callbacks.dashboard.every_n_steps``.

The loss terms (``train/J_*``), the learning rate (LearningRateMonitor) and the config (train.py's
``log_hyperparams``) reach W&B through Lightning. This module adds

* :class:`DashboardPanels` (a Lightning callback, ``callbacks.dashboard``) calls
  :func:`log_training_panels` every ``every_n_steps`` training steps with what the step returned: one
  image per panel under ``panels/``, of the first real sample of the batch:

  - ``panels/input``: the target frame A, front | back lens;
  - ``panels/depth``: predicted depth of both lenses, colourised (inverse depth, magma, as
    monodepth2 shows it; black outside the mask M);
  - ``panels/reconstructions``: the reconstructions I_hat^{B beta}_{A alpha} from the first source
    frame, rows alpha = A^f, A^b, columns beta = B^f, B^b (one column without blending);
  - ``panels/blend_choice``: per pixel, which reconstruction the min of J_bimg took (orange: from
    B's front lens, blue: from B's back lens - without blending: from the first / second source
    frame -, grey: auto-masking's identity, black: outside M);
  - ``panels/footprint``: the floor GT points of J_fcl (mask M_f, green) over the input;
  - ``panels/camera``: the camera of each lens: the projection surface z(w) and the ray angle
    along the image's centre row, against the true lens where the dataset knows it (dashed);
  - ``panels/point_cloud``: a ``wandb.Object3D``, the sample's fused 360-degree point cloud in the robot
    frame (both lenses' predicted depth through their predicted cameras, coloured, inside M).

* :func:`log_results_table`: the final metrics as ``wandb.Table`` s, and :func:`finish_wandb_run`
  (both called at the end of a run by :func:`depth360.results.write_results`).

Both are no-ops, costing a few attribute lookups, without W&B (no WandbLogger / no active run), and
log on global rank 0 only, so DDP runs are unaffected.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import lightning as L
import numpy as np
import torch

from depth360.cameras.lenses import lenses_from_camera_json
from depth360.metrics import DEPTH_METRICS

#: Panel colours (RGB in [0, 1]).
FRONT_SOURCE = (1.0, 0.55, 0.0)
BACK_SOURCE = (0.1, 0.45, 1.0)
IDENTITY = (0.55, 0.55, 0.55)
FOOTPRINT = (0.1, 1.0, 0.2)
LENS_COLOURS = ("tab:orange", "tab:blue")


# ---------------------------------------------------------------------------------------- loggers
def wandb_logger(module) -> Any | None:
    """The module's WandbLogger, or None (no trainer, or no W&B among its loggers)."""
    trainer = getattr(module, "_trainer", None)
    if trainer is None:
        return None
    from lightning.pytorch.loggers import WandbLogger

    for lg in trainer.loggers:
        if isinstance(lg, WandbLogger):
            return lg
    return None


def _is_global_zero(module) -> bool:
    trainer = getattr(module, "_trainer", None)
    return bool(getattr(trainer, "is_global_zero", True))


# ---------------------------------------------------------------------------------------- images
def to_image(x: torch.Tensor) -> np.ndarray:
    """``(3, h, w)`` float in [0, 1] -> ``(h, w, 3)`` uint8."""
    return (x.detach().float().clamp(0, 1).permute(1, 2, 0).cpu().numpy() * 255.0 + 0.5).astype(np.uint8)


def colourise(values: torch.Tensor, valid: torch.Tensor | None = None, cmap: str = "magma") -> np.ndarray:
    """``(h, w)`` values -> ``(h, w, 3)`` uint8 through a matplotlib colour map.

    The range is the 95th percentile of the valid values (monodepth2's disparity display); invalid
    pixels are black.
    """
    import matplotlib

    v = values.detach().float().cpu()
    ok = torch.ones_like(v, dtype=torch.bool) if valid is None else valid.detach().cpu().bool()
    sel = v[ok]
    lo = float(sel.min()) if sel.numel() else 0.0
    hi = float(torch.quantile(sel, 0.95)) if sel.numel() else 1.0
    norm = ((v - lo) / max(hi - lo, 1e-8)).clamp(0, 1).numpy()
    rgb = matplotlib.colormaps[cmap](norm)[..., :3]
    rgb[~ok.numpy()] = 0.0
    return (rgb * 255.0 + 0.5).astype(np.uint8)


def hstack(images: Sequence[np.ndarray], gap: int = 2) -> np.ndarray:
    """Images of one height side by side, with a white gap."""
    h = images[0].shape[0]
    sep = np.full((h, gap, 3), 255, np.uint8)
    out = [images[0]]
    for im in images[1:]:
        out += [sep, im]
    return np.concatenate(out, axis=1)


def vstack(images: Sequence[np.ndarray], gap: int = 2) -> np.ndarray:
    w = max(im.shape[1] for im in images)
    padded = [np.pad(im, ((0, 0), (0, w - im.shape[1]), (0, 0)), constant_values=255) for im in images]
    sep = np.full((gap, w, 3), 255, np.uint8)
    out = [padded[0]]
    for im in padded[1:]:
        out += [sep, im]
    return np.concatenate(out, axis=0)


def choice_image(choice: torch.Tensor, valid: torch.Tensor, source_lenses: Sequence[int], n_recon: int):
    """``(h, w)`` argmin index of J_bimg's min -> colours by where the chosen reconstruction came from.

    Indices ``< n_recon`` are reconstructions ordered source-frame-major over ``source_lenses``;
    larger ones are auto-masking's identity entries. With two source lenses (blending) the colour is
    the source lens (front / back); with one, the source frame (first / second).
    """
    c = choice.detach().cpu().long()
    palette = torch.tensor([FRONT_SOURCE, BACK_SOURCE], dtype=torch.float32)
    recon = c.clamp(max=n_recon - 1)
    if len(source_lenses) > 1:
        index = torch.tensor(list(source_lenses), dtype=torch.long)[recon % len(source_lenses)]
    else:
        index = recon % 2
    rgb = palette[index]
    rgb[c >= n_recon] = torch.tensor(IDENTITY)
    rgb[~valid.detach().cpu().bool()] = 0.0
    return (rgb.numpy() * 255.0 + 0.5).astype(np.uint8)


def overlay(image: np.ndarray, points: torch.Tensor, colour=FOOTPRINT) -> np.ndarray:
    """Paint the pixels of a ``(h, w)`` bool mask on an image."""
    out = image.copy()
    out[points.detach().cpu().bool().numpy()] = (np.array(colour) * 255).astype(np.uint8)
    return out


# ---------------------------------------------------------------------------------------- camera plot
def camera_curves(camera, n: int = 64) -> dict[str, np.ndarray]:
    """Ray angle (degrees) along the centre row, u in [0, 1), and the surface z(w) where it has one.

    ``camera``: any :class:`~depth360.cameras.CameraModel` batch; its first camera is drawn.
    """
    batch = camera.batch_size
    u = torch.linspace(0.0, 1.0, n + 1, dtype=torch.float64)[:-1]
    uv = torch.stack([u, torch.zeros_like(u)], -1).to(camera.dtype).to(camera.device)
    rays, valid = camera.unproject_uv(uv.unsqueeze(0).expand(batch, -1, -1))
    rays, valid = rays[0].detach().double().cpu(), valid[0].cpu()
    theta = torch.rad2deg(torch.atan2(rays[:, :2].norm(dim=-1), rays[:, 2]))
    theta[~valid] = math.nan
    out = {"u": u.numpy(), "theta": theta.numpy()}
    if hasattr(camera, "surface") and hasattr(camera, "b"):
        w = torch.linspace(0.0, 1.0, n, dtype=camera.dtype, device=camera.device)
        out["w"] = w.double().cpu().numpy()
        out["z"] = camera.surface(w.unsqueeze(0).expand(batch, -1))[0].detach().double().cpu().numpy()
        out["b"] = camera.b[0].detach().double().cpu().numpy()
        out["h"] = camera.h[0].detach().double().cpu().numpy()
    elif type(camera).__name__ == "HalfSphereCamera":
        w = np.linspace(0.0, 1.0, n)
        out["w"], out["z"] = w, np.sqrt(np.clip(1.0 - w * w, 0.0, None))
    return out


def lens_curve(lens, u: np.ndarray) -> np.ndarray:
    """Ray angle (degrees) of a true :class:`~depth360.cameras.Lens` at ``(u, 0)``."""
    uv = torch.stack([torch.from_numpy(u), torch.zeros(len(u), dtype=torch.float64)], -1)
    rays, valid = lens.unproject(uv)
    theta = torch.rad2deg(torch.atan2(rays[:, :2].norm(dim=-1), rays[:, 2]))
    theta[~valid] = math.nan
    return theta.numpy()


def camera_figure(cameras: Sequence, true_lenses: Sequence | None, names=("front", "back")) -> np.ndarray:
    """The camera panel: surface z(w) (left) and ray angle along the centre row (right), per lens."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 3.2), dpi=80)
    FigureCanvasAgg(fig)
    ax_s, ax_t = fig.subplots(1, 2)
    for i, cam in enumerate(cameras):
        c = camera_curves(cam)
        colour, name = LENS_COLOURS[i % 2], names[i] if i < len(names) else f"lens {i}"
        if "z" in c:
            ax_s.plot(c["w"], c["z"], color=colour, label=name)
        if "b" in c:
            ax_s.plot(c["b"], c["h"], "o", color=colour, markersize=2)
        ax_t.plot(c["u"], c["theta"], color=colour, label=f"{name} (model)")
        if true_lenses and i < len(true_lenses) and true_lenses[i] is not None:
            ax_t.plot(c["u"], lens_curve(true_lenses[i], c["u"]), "--", color=colour, label=f"{name} (true)")
    ax_s.set(title="projection surface z(w)", xlabel="w", ylabel="z")
    ax_t.set(title="ray angle along the centre row", xlabel="u (normalised)", ylabel="angle (deg)")
    for ax in (ax_s, ax_t):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def _true_lenses(module, flipped: bool, cache: dict) -> list | None:
    """The dataset's true lenses (camera.json of the real training set), looked up once (``cache``)."""
    if "lenses" not in cache:
        dm = getattr(getattr(module, "_trainer", None), "datamodule", None)
        ds = (getattr(dm, "train_sets", None) or {}).get("real")
        cache["lenses"] = lenses_from_camera_json(getattr(ds, "camera", None), module.n_lenses)
    lenses = cache["lenses"]
    if not lenses:
        return None
    if flipped:  # a mirrored sample sees the mirrored lens
        return [dataclasses.replace(lens, cx=-lens.cx) for lens in lenses]
    return list(lenses)


# ---------------------------------------------------------------------------------------- panels
@torch.no_grad()
def training_panels(
    module, batch: Mapping, extras: Mapping, cache: dict | None = None
) -> dict[str, tuple[np.ndarray, str]]:
    """``{key: (image, caption)}`` of the first real sample (see the module docstring); ``cache`` keeps
    the dataset's true lenses between calls."""
    real = batch["real"]
    target, mask = real["target"][0], real["mask"][0]  # (L, 3, h, w), (L, 1, h, w)
    n = target.shape[0]
    lens_names = ["front", "back"][:n]
    inputs = [to_image(target[a]) for a in range(n)]
    panels: dict[str, tuple[np.ndarray, str]] = {
        "panels/input": (hstack(inputs), "target frame A: " + " | ".join(lens_names))
    }
    if "disp" in extras:
        disp = extras["disp"].view(-1, n, *extras["disp"].shape[-3:])[0]  # (L, 1, h, w)
        depth = module.depth_at_input_size(disp)
        panels["panels/depth"] = (
            hstack([colourise(1.0 / depth[a, 0], mask[a, 0]) for a in range(n)]),
            "predicted depth (shown as inverse depth, magma): " + " | ".join(lens_names),
        )
    blending = len(module.source_lenses(0)) > 1
    if "recon" in extras:
        recon = extras["recon"][0]  # (L, R, 3, h, w)
        rows = []
        for a in range(n):
            srcs = module.source_lenses(a)
            rows.append(hstack([to_image(recon[a, j]) for j in range(len(srcs))]))
        targets = ", ".join(f"A^{name[0]}" for name in lens_names)
        beta = "columns B^f, B^b" if blending else "from the same lens of B"
        panels["panels/reconstructions"] = (
            vstack(rows),
            f"reconstructions from the first source frame: rows {targets}; {beta}",
        )
    if "choice" in extras:
        images = []
        for a, choice in enumerate(extras["choice"]):
            srcs = module.source_lenses(a)
            n_recon = extras["recon"].shape[2] if "recon" in extras else len(srcs)
            images.append(choice_image(choice[0, 0], mask[a, 0], srcs, n_recon))
        source = "orange = from B^f, blue = from B^b" if blending else "orange / blue = 1st / 2nd source"
        panels["panels/blend_choice"] = (
            hstack(images),
            f"J_bimg's per-pixel choice: {source}, grey = identity (auto-masking)",
        )
    if extras.get("footprint"):
        images = [overlay(inputs[a], fp[0, 0]) for a, fp in enumerate(extras["footprint"])]
        count = int(sum(int(fp[0].sum()) for fp in extras["footprint"]))
        panels["panels/footprint"] = (hstack(images), f"floor GT points of J_fcl (M_f): {count} pixels")
    if extras.get("cameras"):
        flipped = bool(real["flipped"][0]) if "flipped" in real else False
        true = _true_lenses(module, flipped, {} if cache is None else cache)
        panels["panels/camera"] = (
            camera_figure(extras["cameras"], true, lens_names),
            f"{module.camera_cfg.model} camera" + (" vs the true lens (dashed)" if true else ""),
        )
    return panels


def training_point_cloud(
    module, batch: Mapping, extras: Mapping, max_points: int = 20000
) -> np.ndarray | None:
    """``(N, 6)`` float32 ``x, y, z, r, g, b`` (robot frame, metres; colours 0..255) of the first real
    sample: every lens's predicted depth back-projected with its predicted camera (the fused 360-degree
    cloud of ``depth360.predict``), inside the mask; None without depth or cameras in ``extras``."""
    if "disp" not in extras or not extras.get("cameras"):
        return None
    from depth360.geometry import robot_frame_points

    real = batch["real"]
    target, mask = real["target"], real["mask"]  # (B, L, 3, h, w), (B, L, 1, h, w)
    b, n = target.shape[:2]
    with torch.no_grad():
        depth = module.depth_at_input_size(extras["disp"].detach()).view(b, n, 1, *target.shape[-2:])
        cameras = extras["cameras"]
        z = torch.stack(
            [module.z_depth(depth[:, a], cameras[a].rays(*target.shape[-2:])[0].detach()) for a in range(n)],
            1,
        )
        T_r = [module.T_rf, module.T_rb][:n]
        points, in_view = robot_frame_points(z, [c for c in cameras], T_r)
    keep = (in_view[0] & mask[0].bool()).squeeze(1)  # (L, h, w)
    xyz = points[0].detach().permute(0, 2, 3, 1)[keep].float().cpu().numpy()
    rgb = (target[0].detach().permute(0, 2, 3, 1)[keep].clamp(0, 1) * 255.0).float().cpu().numpy()
    cloud = np.concatenate([xyz, rgb], axis=1)
    cloud = cloud[np.isfinite(cloud).all(axis=1)]
    if len(cloud) > max_points:
        cloud = cloud[np.linspace(0, len(cloud) - 1, max_points).astype(np.int64)]
    return cloud.astype(np.float32)


def log_training_panels(
    module, batch: Mapping, extras: Mapping, cache: dict | None = None, step: int | None = None
) -> None:
    """Log the image panels of a training step to W&B (no-op without a WandbLogger; rank 0 only) at
    ``step`` (default: the module's global step)."""
    logger = wandb_logger(module)
    if logger is None or not _is_global_zero(module) or "real" not in batch or not extras:
        return
    import wandb

    panels = training_panels(module, batch, extras, cache)
    media: dict[str, Any] = {k: wandb.Image(img, caption=cap) for k, (img, cap) in panels.items()}
    cloud = training_point_cloud(module, batch, extras)
    if cloud is not None and len(cloud):
        media["panels/point_cloud"] = wandb.Object3D(cloud)
    logger.log_metrics(media, step=module.global_step if step is None else step)


class DashboardPanels(L.Callback):
    """Draw the training panels every ``every_n_steps`` steps (0 = never; None: the module's
    ``log_images_every_n_steps``) from what the training step returned (``outputs["extras"]``)."""

    def __init__(self, every_n_steps: int | None = None) -> None:
        if every_n_steps is not None and every_n_steps < 0:
            raise ValueError(f"every_n_steps: expected >= 0 (0 = never), got {every_n_steps}")
        self.every_n_steps = every_n_steps
        self._cache: dict = {}
        self._step = 0

    def period(self, pl_module) -> int:
        if self.every_n_steps is not None:
            return int(self.every_n_steps)
        return int(pl_module.hparams.get("log_images_every_n_steps", 0) or 0)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx: int) -> None:
        self._step = trainer.global_step  # what the training step sees (before the optimiser step)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx: int) -> None:
        n = self.period(pl_module)
        if not n or self._step % n or not isinstance(outputs, Mapping):
            return
        log_training_panels(pl_module, batch, outputs.get("extras") or {}, self._cache, self._step)


# ---------------------------------------------------------------------------------------- tables
def metrics_rows(metrics: Mapping[str, float | None], stage: str = "test") -> list[list]:
    """Rows ``[set, mode, *DEPTH_METRICS]`` of ``{"test/<set>[/floor]/<metric>[_ms]": value}``."""
    rows: dict[tuple[str, str], dict[str, float | None]] = {}
    for key, value in metrics.items():
        parts = key.split("/")
        if len(parts) < 3 or parts[0] != stage or "camera" in parts:
            continue
        name = parts[-1]
        ms = name.endswith("_ms")
        base = name[:-3] if ms else name
        if base in DEPTH_METRICS:
            rows.setdefault(("/".join(parts[1:-1]), "median-scaled" if ms else "raw"), {})[base] = value
    return [[s, mode, *(vals.get(m) for m in DEPTH_METRICS)] for (s, mode), vals in sorted(rows.items())]


def log_results_table(record: Mapping[str, Any]) -> None:
    """The final metrics of a run as W&B tables (no-op without an active W&B run)."""
    wandb = sys.modules.get("wandb")  # never imported: no run to log to
    if wandb is None or getattr(wandb, "run", None) is None:
        return
    metrics = record.get("metrics", {})
    rows = metrics_rows(metrics)
    if not rows:
        return
    report = record.get("report", {})
    row_label = report.get("row") or record.get("task_name")
    data = {
        "test/metrics_table": wandb.Table(
            columns=["row", "set", "mode", *DEPTH_METRICS], data=[[row_label, *r] for r in rows]
        )
    }
    camera = [
        ["/".join(k.split("/")[1:-1]), k.split("/")[-1], v]
        for k, v in sorted(metrics.items())
        if k.startswith("test/") and "/camera/" in k
    ]
    if camera:
        data["test/camera_table"] = wandb.Table(columns=["set/camera/lens", "metric", "value"], data=camera)
    wandb.run.log(data)
    wandb.run.summary["report/row"] = row_label
    wandb.run.summary["report/median_scaled"] = bool(report.get("median_scaled", False))
    for name, value in (record.get("table_metrics") or {}).items():
        wandb.run.summary[f"report/{name}"] = value


def finish_wandb_run() -> None:
    """Close the active W&B run (the jobs of a multirun share a process: each starts its own run)."""
    wandb = sys.modules.get("wandb")
    if wandb is not None and getattr(wandb, "run", None) is not None:
        wandb.finish()


__all__ = [
    "DashboardPanels",
    "camera_figure",
    "finish_wandb_run",
    "log_results_table",
    "log_training_panels",
    "metrics_rows",
    "training_panels",
    "wandb_logger",
]
