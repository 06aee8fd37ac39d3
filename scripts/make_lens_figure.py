"""Figure: the learned lens against the simulator's true lens (docs/lens.md).

    python scripts/make_lens_figure.py --run "global=runs/d_global_s0" --run "paper head=runs/d_paper_head" \
        --out docs/figures/lens_recovery.png [--preset ladder] [--frames 16]

Each ``--run`` is ``label=<run dir or .ckpt>`` (a run dir uses its ``checkpoints/last.ckpt``). The run's
camera on ``--frames`` evenly spaced test frames of the preset's clean sequences is averaged per lens
(the evaluation's mean camera; a global lens is the same on every frame). Top row: ray angle against
the distance from the true principal point, the true lens as a line; bottom row: the ray-angle error
(median and max over the pixels at each radius). One column per lens. Prints each run's errors.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import torch
from _figures import labelled_runs, save

from depth360.cameras import lenses_from_camera_json, ray_angle_error
from depth360.cameras.known import lens_rays
from depth360.config import LENS_NAMES
from depth360.data import GSSequenceDataset
from depth360.metrics import MeanCamera, camera_errors

SIZE = 256
BINS = 32


def mean_cameras(model, ds: GSSequenceDataset, frames: int) -> list:
    """The model's camera per lens averaged over ``frames`` evenly spaced test frames."""
    mean = MeanCamera(model.n_lenses, model.camera.vector_size)
    step = max(1, len(ds) // frames)
    for i in range(0, len(ds), step)[:frames]:
        image = torch.nn.functional.interpolate(ds[i]["target"], model.lens_size, mode="area")
        with torch.no_grad():
            _, cams = model.predict_eval(image[None])
        mean.update(cams)
    return mean.compute()


def angle_and_error(camera, lens) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per pixel seen by the true lens: true radius from its principal point, true and learned ray
    angle (degrees), ray-angle error (degrees)."""
    err, mask = ray_angle_error(camera, lens, SIZE, SIZE)
    rays = camera.rays(SIZE, SIZE)[0].to(torch.float64)[0].permute(1, 2, 0)
    learned = torch.rad2deg(torch.acos((rays[..., 2] / rays.norm(dim=-1)).clamp(-1, 1)))
    true, _ = lens_rays(lens, SIZE, SIZE)
    theta = torch.rad2deg(torch.acos(true[..., 2].clamp(-1, 1)))
    u = (2 * torch.arange(SIZE, dtype=torch.float64) + 1) / SIZE - 1
    vv, uu = torch.meshgrid(u, u, indexing="ij")
    radius = torch.sqrt((uu - lens.cx) ** 2 + (vv - lens.cy) ** 2)
    m = mask[0]
    return radius[m], theta[m], learned[m], err[0][m]


def binned(radius: torch.Tensor, values: torch.Tensor, reduce: str) -> tuple[list[float], list[float]]:
    edges = torch.linspace(0, float(radius.max()), BINS + 1, dtype=radius.dtype)
    xs, ys = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (radius >= lo) & (radius < hi)
        if sel.any():
            xs.append(float(0.5 * (lo + hi)))
            v = values[sel]
            ys.append(float(v.median() if reduce == "median" else v.max()))
    return xs, ys


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", action="append", required=True, help="label=<run dir or checkpoint>")
    ap.add_argument("--preset", default="ladder")
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cache-dir", default=os.environ.get("DEPTH360_CACHE", "data_cache"))
    args = ap.parse_args()
    from depth360.sim import ensure_builtin

    paths = ensure_builtin(args.preset, cache_dir=args.cache_dir)
    # The clean sim-domain sequences where the preset writes them (the ladder's), else the real
    # domain's (the default preset: both domains share the lenses).
    root = paths.gs_sim_root if paths.gs_sim_root is not None else paths.gs_root
    runs = labelled_runs(args.run)
    size = runs[0][1].lens_size
    ds = GSSequenceDataset(root, "test", size, mode="eval")
    lenses = lenses_from_camera_json(ds.camera, 2)
    fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex="col")
    for col, (name, lens) in enumerate(zip(LENS_NAMES, lenses)):
        true_drawn = False
        for label, model in runs:
            cam = mean_cameras(model, ds, args.frames)[col]
            radius, theta, learned, err = angle_and_error(cam, lens)
            if not true_drawn:
                axes[0, col].plot(*binned(radius, theta, "median"), "k-", lw=2, label="true lens")
                true_drawn = True
            e = camera_errors(cam, lens, SIZE)
            tag = f"{label} (median {e['ray_err_median_deg']:.2f}°, max {e['ray_err_max_deg']:.2f}°)"
            print(f"{name} {tag}, principal point {100 * e['principal_point_err']:.2f} % of the image")
            line = axes[0, col].plot(*binned(radius, learned, "median"), "--", label=tag)[0]
            axes[1, col].plot(
                *binned(radius, err, "median"), "-", color=line.get_color(), label=f"{label} median"
            )
            axes[1, col].plot(*binned(radius, err, "max"), ":", color=line.get_color(), label=f"{label} max")
        axes[0, col].set_title(f"{name} lens ({lens.family} {lens.fov_deg:.0f}°)", fontsize=9)
        axes[0, col].set_ylabel("ray angle (°)")
        axes[1, col].set_ylabel("ray-angle error (°)")
        axes[1, col].set_xlabel("distance from the true principal point (image half-widths)")
        axes[0, col].legend(fontsize=6)
        axes[1, col].legend(fontsize=6)
    save(fig, args.out)


if __name__ == "__main__":
    main()
