"""Render sample frames of the built-in simulator into ``docs/figures/sim_samples.png``.

    PYTHONPATH=src python scripts/make_sim_figure.py [--out docs/figures/sim_samples.png]

Rows: ``sim`` and ``real`` domain frames of the default preset (front | back lens, 256x128 shown at
2x); next to each image its GT Z-depth (turbo colour map, 0-8 m, black = no depth) with the rigid
mask and the floor mask outlined. A KITTI-style pinhole frame with its projected velodyne points
closes the figure.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import torch

from depth360.sim import (
    FisheyeRenderer,
    PinholeRenderer,
    SensorRun,
    compose,
    lidar_scan,
    noise_tile,
    plan_run,
    spec_from_config,
)
from depth360.sim.generate import _rig_rays, _vignette, build_scene, kitti_rig, palette, scene_seed
from depth360.sim.sensor import to_uint8

SCALE = 2
MAX_DEPTH = 8.0


def colour_depth(depth: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """``(H, W)`` metres -> ``(H, W, 3)`` uint8 RGB (turbo on inverse depth; black where 0)."""
    inv = np.where(depth > 0, np.clip(0.3 / np.maximum(depth, 1e-3), 0, 1) ** 0.6, 0)
    rgb = cv2.applyColorMap((inv * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1].copy()
    rgb[depth <= 0] = 0
    if mask is not None:
        rgb[~mask] = (rgb[~mask] * 0.35).astype(np.uint8)
    return rgb


def outline(img: np.ndarray, mask: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    edge = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    out = img.copy()
    out[edge] = colour
    return out


def up(img: np.ndarray) -> np.ndarray:
    return cv2.resize(img, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_NEAREST)


def label(img: np.ndarray, text: str) -> np.ndarray:
    bar = np.full((22, img.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([bar, img], 0)


def fisheye_row(spec, domain: str, index: int, frame: int) -> np.ndarray:
    dom = spec.domains[domain]
    seed = scene_seed(spec.seed, domain, "train", index)
    scene = build_scene(spec, domain, seed)
    run = plan_run(scene, frame + 1, spec.trajectory, seed)
    rays = _rig_rays(spec)
    f = FisheyeRenderer(rays, dom.shading).render(
        scene, tuple(run.poses[frame]), noise_tile(palette(spec, domain).tile_seed)
    )
    if dom.sensor is not None:
        sensor = SensorRun(dom.sensor, _vignette(spec, dom.sensor.vignetting), seed)
        rgb = sensor.capture(f.radiance, dom.shading.exposure)
        ok, buf = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, dom.sensor.jpeg_quality])
        rgb = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]
    else:
        rgb = to_uint8(f.image)
    mask = rays.mask.numpy()
    depth = outline(colour_depth(f.depth.numpy(), mask), f.floor.numpy() & mask, (255, 255, 255))
    gap = np.full((rgb.shape[0] * SCALE, 8, 3), 255, np.uint8)
    title = f"{domain} domain, scene {seed}, frame {frame}: RGB (front | back)    GT Z-depth, floor outlined"
    return label(np.concatenate([up(rgb), gap, up(depth)], 1), title)


def kitti_row(spec, width: int) -> np.ndarray:
    rig = kitti_rig(spec)
    dom = spec.domains[spec.kitti.domain]
    seed = scene_seed(spec.seed, "kitti", "train", 0)
    scene = build_scene(spec, spec.kitti.domain, seed)
    run = plan_run(scene, spec.kitti.frames, spec.trajectory, seed)
    tile = noise_tile(palette(spec, spec.kitti.domain).tile_seed)
    renderer = PinholeRenderer(rig, dom.shading)
    # Show the frame of the drive that looks farthest (a corridor rather than a wall).
    views = [(renderer.render(scene, tuple(p), tile), tuple(p)) for p in run.poses[::4]]
    (radiance, _), pose = max(views, key=lambda v: float(v[0][1].median()))
    rgb = to_uint8(1.0 - torch.exp(-dom.shading.exposure * radiance))
    pts = lidar_scan(rig, scene, pose, tile, dom.shading.sectors)
    R, T = rig.velo_to_cam0()
    P = rig.P_rect_02()
    cam = pts[:, :3] @ R.T + T
    im = cam @ P[:, :3].T + P[:, 3]
    front = im[:, 2] > 0.5
    u, v, z = im[front, 0] / im[front, 2], im[front, 1] / im[front, 2], im[front, 2]
    overlay = rgb.copy()
    colours = cv2.applyColorMap((np.clip(2.0 / z, 0, 1) * 255).astype(np.uint8)[:, None], cv2.COLORMAP_TURBO)[
        :, 0, ::-1
    ]
    for x, y, c in zip(np.round(u).astype(int), np.round(v).astype(int), colours):
        if 0 <= x < rig.width and 0 <= y < rig.height:
            overlay[y, x] = c
    row = np.concatenate([rgb, np.full((rig.height, 8, 3), 255, np.uint8), overlay], 1)
    scale = width / row.shape[1]
    row = cv2.resize(row, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    return label(row, "KITTI-style pinhole (image_02) and its velodyne points projected with the calib files")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "figures" / "sim_samples.png")
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    spec = spec_from_config(compose("default"))
    rows = [fisheye_row(spec, "sim", 0, 20), fisheye_row(spec, "sim", 3, 40),
            fisheye_row(spec, "real", 1, 30),
            fisheye_row(spec, "real", 5, 60)]  # fmt: skip
    rows.append(kitti_row(spec, rows[0].shape[1]))
    sep = np.full((6, rows[0].shape[1], 3), 255, np.uint8)
    figure = np.concatenate([r for row in rows for r in (row, sep)][:-1], 0)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), figure[..., ::-1])
    print(f"wrote {out} ({figure.shape[1]}x{figure.shape[0]})")


if __name__ == "__main__":
    main()
