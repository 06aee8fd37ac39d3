"""What ``depth360.predict`` gives for one spherical frame: input | depth, and the fused 360-degree cloud.

    python scripts/make_predict_figure.py --ckpt <run>/checkpoints/last.ckpt \
        --image data_cache/sim-ladder/gs/test_000/images/000040.jpg --out docs/figures/predict.png

Runs the prediction tool itself (``depth360.predict.run``, mask from the checkpoint's data) into a
temporary folder and draws its outputs: the input | depth image it wrote (log range, near bright) and
its PLY cloud in the robot frame (x forward, y left, z up), seen from above and obliquely, coloured with
the input.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import cv2
import matplotlib.pyplot as plt
import numpy as np
from _figures import save
from hydra import compose, initialize_config_dir

from depth360 import CONF_DIR
from depth360.io_ply import read_ply
from depth360.predict import run as predict


def _cloud_axes(fig, spec, points: np.ndarray, colours: np.ndarray, title: str, limit: float) -> None:
    keep = (np.abs(points[:, :2]) < limit).all(1)
    p, c = points[keep], colours[keep] / 255.0
    ax = fig.add_subplot(spec[0])
    ax.scatter(-p[:, 1], p[:, 0], c=c, s=1, linewidths=0)
    ax.set_aspect("equal")
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    ax.set_xlabel("-y (m, right)")
    ax.set_ylabel("x (m, forward)")
    ax.set_title(f"{title}: from above")
    ax3 = fig.add_subplot(spec[1], projection="3d")
    ax3.scatter(p[:, 0], p[:, 1], p[:, 2], c=c, s=0.5, linewidths=0)
    ax3.view_init(elev=25, azim=-135)
    ax3.set_xlim(-limit, limit)
    ax3.set_ylim(-limit, limit)
    ax3.set_zlim(0, 2.5)
    ax3.set_title(f"{title}: oblique")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", required=True)
    ap.add_argument("--image", required=True, help="a spherical front | back frame")
    ap.add_argument("--out", required=True)
    ap.add_argument("--limit", type=float, default=4.0, help="half-width of the cloud views (m)")
    ap.add_argument("--stride", type=int, default=1, help="every n-th pixel of the cloud")
    args = ap.parse_args()
    image = Path(args.image)
    with tempfile.TemporaryDirectory() as tmp, initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        cfg = compose(
            "predict",
            [
                f"ckpt={args.ckpt}",
                f"input={image}",
                f"out={tmp}",
                f"ply_stride={args.stride}",
                "progress=false",
            ],
        )
        predict(cfg)
        side = cv2.imread(str(Path(tmp) / "vis" / f"{image.stem}.png"))[..., ::-1]
        points, colours = read_ply(Path(tmp) / "points" / f"{image.stem}.ply")
    fig = plt.figure(figsize=(12, 8))
    grid = fig.add_gridspec(2, 2, height_ratios=[1, 1.6])
    ax = fig.add_subplot(grid[0, :])
    ax.imshow(side)
    ax.set_title("input (front | back) | predicted depth (log range, near bright, per-image percentiles)")
    ax.axis("off")
    _cloud_axes(fig, (grid[1, 0], grid[1, 1]), points, colours, "fused 360° cloud", args.limit)
    save(fig, args.out)
    print(f"{len(points)} points; depth image {side.shape[1] // 2}x{side.shape[0]} per input")


if __name__ == "__main__":
    main()
