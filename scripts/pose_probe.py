"""Does the pose network learn ego-motion from J_pose alone? (docs/ladder.md, rung b)

    python scripts/pose_probe.py [--steps 800] [--lr 5e-4] [--output-scale 0.01] [--gap-scaled]
        [--scale 0.5] [--input spherical|panorama] [--batch 4] [--cache-dir data_cache]
    python scripts/pose_probe.py --eval <run>/checkpoints/<ckpt> [--split test] [--samples 96]

Trains a fresh f_pose on J_pose (the velocity-integrated relative poses of the `ladder` preset's clean
training sequences, one source on each side of each target within +-5 frames, the 360 view at half
resolution as rung b) and prints, every 25 steps, the window's mean J_pose beside the zero-motion
level (J_pose of the identity pose on the same samples). ``--input panorama`` gives f_pose the frame as
one equirectangular view through the preset's true lens (``model.pose_input=panorama``) instead of the
two lenses side by side. ``--gap-scaled`` multiplies the predicted
motion by the frame gap (a per-frame velocity); ``--output-scale`` replaces monodepth2's 0.01.

``--eval``: instead, a trained run's f_pose against the reference motion on ``--samples`` items of a
split of the same sequences (both sources of each), as a markdown table of the median errors
(depth360.metrics.relative_pose_errors) over all pairs and by how far the robot turned.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import torch
from torch.utils.data import DataLoader

import depth360
from depth360.data import GSSequenceDataset
from depth360.geometry.transforms import invert_transform, pose_from_axis_angle
from depth360.losses.pose import pose_loss
from depth360.metrics import relative_pose_errors
from depth360.nets import pose as pose_nets
from depth360.sim import ensure_builtin


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--lr", type=float, default=5e-4)
    ap.add_argument("--output-scale", type=float, default=None)
    ap.add_argument("--gap-scaled", action="store_true")
    ap.add_argument("--scale", type=float, default=0.5, help="the pose input's scale (rung b: 0.5)")
    ap.add_argument(
        "--input", choices=("spherical", "panorama"), default="spherical", help="model.pose_input"
    )
    ap.add_argument("--cache-dir", default=os.environ.get("DEPTH360_CACHE", "data_cache"))
    ap.add_argument("--eval", metavar="CKPT", default=None, help="a trained run's pose net instead")
    ap.add_argument("--split", default="test")
    ap.add_argument("--samples", type=int, default=96)
    args = ap.parse_args()
    torch.manual_seed(0)
    if args.eval:
        evaluate(args)
        return
    if args.output_scale is not None:
        pose_nets._POSE_SCALE = args.output_scale
    root = ensure_builtin("ladder", cache_dir=args.cache_dir).gs_sim_root
    data = GSSequenceDataset(root, "train", (128, 128), mode="train", n_g=5, m_r=1, source_frames="both")
    loader = DataLoader(data, batch_size=args.batch, shuffle=True, drop_last=True)
    net = pose_nets.PoseNet(18)
    views = true_lens_views(args.input, args.scale)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    batches, window, start = iter(loader), [], time.time()
    for step in range(1, args.steps + 1):
        try:
            batch = next(batches)
        except StopIteration:
            batches = iter(loader)
            batch = next(batches)
        target, sources = batch["target"], batch["sources"]
        loss = zero = 0.0
        view = views(batch)
        for s in range(sources.shape[1]):
            offset = batch["source_offsets"][:, s]
            view_t, view_s = view(target), view(sources[:, s])
            if args.gap_scaled:
                before = (offset < 0).view(-1, 1, 1, 1)
                first, second = torch.where(before, view_s, view_t), torch.where(before, view_t, view_s)
                axis_angle, translation = net(first, second)
                gap = offset.abs().to(axis_angle.dtype).view(-1, 1)
                T = pose_from_axis_angle(axis_angle * gap, translation * gap)
                T = torch.where(before.view(-1, 1, 1), invert_transform(T), T)
            else:
                T = pose_nets.ordered_pose(net, view_t, view_s, offset)
            loss = loss + pose_loss(T, batch["T_ref"][:, s]) / sources.shape[1]
            zero = zero + pose_loss(torch.eye(4).expand_as(T), batch["T_ref"][:, s]) / sources.shape[1]
        opt.zero_grad()
        loss.backward()
        opt.step()
        window.append((float(loss), float(zero)))
        if step % 25 == 0:
            j, z = (sum(v) / len(window) for v in zip(*window))
            took = time.time() - start
            print(f"step {step}: J_pose {j:.4f}  zero-motion {z:.4f}  ({took:.0f} s)", flush=True)
            window = []


def true_lens_views(mode: str, scale: float):
    """``batch -> (images -> f_pose's view)`` for ``model.pose_input=mode``; a panorama reads the batch's
    frames through the ``ladder`` preset's true lenses (conf/camera/known_builtin.yaml), mirrored with
    each sample."""
    if mode != "panorama":
        return lambda batch: pose_nets.pose_input_view(mode, scale)
    import yaml

    from depth360.cameras.providers import camera_provider
    from depth360.config import CameraConfig, from_mapping
    from depth360.geometry import CameraRig

    conf = Path(depth360.__file__).parent / "conf/camera/known_builtin.yaml"
    known = yaml.safe_load(conf.read_text())["known"]
    provider = camera_provider(
        from_mapping(CameraConfig, {"model": "known", "known": known}, "camera"), 2, (128, 128)
    )
    R_fb = CameraRig().T_fb()[:3, :3]

    def views(batch: dict):
        cameras = provider(None, len(batch["target"]), batch.get("flipped"))
        return pose_nets.pose_input_view("panorama", scale, cameras, R_fb)

    return views


#: ``|reference yaw|`` bins (degrees) of the evaluation table.
YAW_BINS = ((0, 2), (2, 5), (5, 10), (10, 180))


def evaluate(args) -> None:
    from depth360.inference import load_model

    model = load_model(args.eval, arg="--eval")
    root = ensure_builtin("ladder", cache_dir=args.cache_dir).gs_sim_root
    data = GSSequenceDataset(
        root, args.split, model.lens_size, mode="train", n_g=5, m_r=1, source_frames="both"
    )
    picked = torch.randperm(len(data), generator=torch.Generator().manual_seed(0))[: args.samples].tolist()
    parts = []
    with torch.no_grad():
        for batch in DataLoader(torch.utils.data.Subset(data, picked), batch_size=8):
            T = model.predict_poses(batch["target"], batch["sources"], batch["source_offsets"])
            parts.append(relative_pose_errors(T.flatten(0, 1), batch["T_ref"].flatten(0, 1)))
    errs = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
    turn = errs["target_yaw_deg"].abs()
    keys = ("rotation_deg", "yaw_deg", "tilt_deg", "translation_m", "translation_ratio")
    print(f"{args.eval}: {len(turn)} pairs of the {args.split} split, median errors")
    print("| pairs | n | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 2) + "|")
    rows = [("all", torch.ones_like(turn, dtype=torch.bool))]
    rows += [(f"turn {lo}-{hi} deg", (turn >= lo) & (turn < hi)) for lo, hi in YAW_BINS]
    for name, sel in rows:
        if sel.any():
            cells = [f"{errs[k][sel].nanmedian():.3f}" for k in keys]
            print(f"| {name} | {int(sel.sum())} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
