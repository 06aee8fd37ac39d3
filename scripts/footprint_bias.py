"""How far is J_fcl's rasterised target D_bar from the floor it stands for? (docs/lens.md, "Rung e")

    python scripts/footprint_bias.py                       # the default job's data, 64 px per lens
    python scripts/footprint_bias.py data.lens_size=[128,128]

Composes the training config (any overrides), builds its data and the module with the simulator's true
lens (``camera=known_builtin``), and for ``--batches`` training batches compares, at every footprint
pixel (the mask M_f), the rasterised ``D_bar`` (:func:`depth360.geometry.footprint_depth`: the footprint
points projected through the camera, the nearest per pixel) with the Z at which the pixel's ray meets
the floor (:func:`depth360.geometry.floor_z`, ``loss.fcl_target=ray``). Printed per band of ray angle
from the optical axis: the pixels, the median ratio ``D_bar / floor Z`` and its 10th / 90th percentiles.
Every footprint point lies on the floor, so a ratio below 1 is the rasteriser's bias: a pixel holds many
points and the nearest wins, so D_bar reads the pixel's near edge - and the steeper the floor is seen,
the larger the spread of Z within a pixel.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

import hydra
import torch
from hydra import compose, initialize_config_dir

from depth360 import CONF_DIR
from depth360.geometry import floor_z


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("overrides", nargs="*", help="training-config overrides (e.g. +experiment=full)")
    ap.add_argument("--batches", type=int, default=8)
    ap.add_argument("--cache-dir", default=os.environ.get("DEPTH360_CACHE", "data_cache"))
    ap.add_argument("--bands", type=float, nargs="+", default=[0, 45, 60, 70, 80, 90])
    args = ap.parse_args()
    torch.manual_seed(0)
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        fixed = [f"paths.cache_dir={Path(args.cache_dir).resolve()}", "paths.output_dir=."]
        cfg = compose("train", [*args.overrides, *fixed, "camera=known_builtin", "data.num_workers=0"])
    datamodule = hydra.utils.instantiate(cfg.data, _convert_="all")
    datamodule.prepare_data()
    datamodule.setup("fit")
    model = hydra.utils.instantiate(cfg.model, _convert_="all").eval()
    rig = datamodule.dataset_rig()
    if rig is not None:  # what the training's RigFromData callback does
        model.rig = rig[1]
        for name in ("T_fb", "T_rf", "T_rb"):
            setattr(model, name, getattr(rig[1], name)())
    ratios: list[torch.Tensor] = []
    angles: list[torch.Tensor] = []
    loader = iter(datamodule.train_dataloader())
    with torch.no_grad():
        for _ in range(args.batches):
            real = next(loader)["real"]
            b = real["target"].shape[0]
            cameras = model.predict_cameras(None, b, real.get("flipped"), intrinsics=real.get("intrinsics"))
            for a, camera in enumerate(cameras):
                foot = real["footprint_poses"], real["footprint_valid"]
                d_bar, mask = model.footprint_depth(*foot, a, camera)
                rays, valid = camera.rays(*model.lens_size)
                z, hits = floor_z(rays, model.T_rf if a == 0 else model.T_rb)
                keep = mask & valid & hits & real["mask"][:, a]
                angle = torch.rad2deg(torch.atan2(rays[:, :2].norm(dim=1, keepdim=True), rays[:, 2:3]))
                ratios.append((d_bar / z.clamp_min(1e-9))[keep])
                angles.append(angle[keep])
    ratio, angle = torch.cat(ratios), torch.cat(angles)
    print(f"footprint pixels: {ratio.numel()} in {args.batches} batches; camera height {model.rig.h_cam} m")
    print("| ray angle | pixels | D_bar / floor Z, median | 10th / 90th percentile |")
    print("|---|---|---|---|")
    for lo, hi in zip(args.bands[:-1], args.bands[1:]):
        sel = (angle >= lo) & (angle < hi)
        if not bool(sel.any()):
            continue
        r = ratio[sel]
        q = torch.quantile(r, torch.tensor([0.1, 0.5, 0.9], dtype=r.dtype))
        print(f"| {lo:.0f}-{hi:.0f} deg | {int(sel.sum())} | {q[1]:.3f} | {q[0]:.3f} / {q[2]:.3f} |")
    q = torch.quantile(ratio, torch.tensor([0.1, 0.5, 0.9], dtype=ratio.dtype))
    print(f"| all | {ratio.numel()} | {q[1]:.3f} | {q[0]:.3f} / {q[2]:.3f} |")
    if not math.isfinite(float(q[1])):
        raise SystemExit("no footprint pixels: does the data carry footprint poses (loss.fcl)?")


if __name__ == "__main__":
    main()
