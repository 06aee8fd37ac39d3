"""Where is the true geometry the clear minimum of J_bimg? (docs/ladder.md, "The setting")

    python scripts/jbimg_landscape.py [--root <GS-style sim sequences>] [--sizes 64 128] [--n-g 1 5]
    python scripts/jbimg_landscape.py --lens --sizes 64 128 --n-g 5      # the lens instead of depth
    python scripts/jbimg_landscape.py --sizes 128 --n-g 5 --automask on --pose-from <run>/checkpoints/<ckpt>

Evaluates J_bimg with the true lens and the reference pose on test-scene samples of the clean `sim`
domain (the `ladder` preset's sequences, generated on first use) for GT depth, GT scaled by 0.5 and
2, GT blurred (structure removed) and a constant, at each lens size, frame gap and auto-mask setting,
and prints a markdown table with each variant's excess over GT. ``--pose-from``: the same with a
trained run's f_pose motion in place of the reference (how much of the depth signal its pose leaves).
With ``--lens``: J_bimg at the GT ranges for the true lens and perturbed ones
(depth360.sim.landscape.lens_variants, auto-masking on).
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from depth360.sim.landscape import VARIANTS, landscape, lens_landscape, load_batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", default=None, help="GS-style sequences with depth and camera.json")
    ap.add_argument("--split", default="test")
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--n-g", type=int, nargs="+", default=[1, 5])
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--automask", choices=["off", "on", "both"], default="both")
    ap.add_argument("--cache-dir", default=os.environ.get("DEPTH360_CACHE", "data_cache"))
    ap.add_argument("--lens", action="store_true", help="vary the lens at the GT ranges instead of depth")
    ap.add_argument("--pose-from", metavar="CKPT", default=None, help="a trained run's f_pose motion")
    args = ap.parse_args()
    torch.set_num_threads(2)
    root = args.root
    if root is None:
        from depth360.sim import ensure_builtin

        root = ensure_builtin("ladder", cache_dir=args.cache_dir).gs_sim_root
    if args.lens:
        lens_table(root, args)
        return
    masks = {"off": [False], "on": [True], "both": [False, True]}[args.automask]
    print("| lens px | N_g | auto-mask | " + " | ".join(VARIANTS) + " |")
    print("|---" * (3 + len(VARIANTS)) + "|")
    start = time.time()
    for size in args.sizes:
        for n_g in args.n_g:
            batch, lenses = load_batch(root, args.split, size, n_g, args.samples)
            if args.pose_from:
                batch = dict(batch, T_ref=learned_motion(args.pose_from, batch))
            for automask in masks:
                vals = landscape(batch, lenses, automask=automask)
                gt = vals["gt"]
                cells = [f"{gt:.4f}"] + [
                    f"{vals[k]:.4f} ({100 * (vals[k] / gt - 1):+.0f} %)" for k in VARIANTS[1:]
                ]
                print(
                    f"| {size} | {n_g} | {'on' if automask else 'off'} | " + " | ".join(cells) + " |",
                    flush=True,
                )
    pose = f"f_pose of {args.pose_from}" if args.pose_from else "reference pose"
    print(f"\n{args.samples} samples of {root} ({args.split}), {pose}, {time.time() - start:.0f} s")


def learned_motion(ckpt: str, batch: dict) -> torch.Tensor:
    """``(B, S, 4, 4)`` T_AB of a trained run's pose network for the batch's targets and sources."""
    from depth360.inference import load_model

    model = load_model(ckpt, arg="--pose-from")
    with torch.no_grad():
        return model.predict_poses(batch["target"], batch["sources"], batch["source_offsets"])


def lens_table(root, args) -> None:
    start = time.time()
    rows = []
    for size in args.sizes:
        for n_g in args.n_g:
            batch, lenses = load_batch(root, args.split, size, n_g, args.samples)
            vals = lens_landscape(batch, lenses)
            if not rows:
                print(
                    "| lens px | N_g | " + " | ".join(f"{k} ({e:.2f}°)" for k, (_, e) in vals.items()) + " |"
                )
                print("|---" * (2 + len(vals)) + "|")
            gt = vals["true"][0]
            cells = [f"{gt:.4f}"] + [
                f"{v:.4f} ({100 * (v / gt - 1):+.1f} %)" for k, (v, _) in vals.items() if k != "true"
            ]
            rows.append(f"| {size} | {n_g} | " + " | ".join(cells) + " |")
            print(rows[-1], flush=True)
    print(
        f"\n{args.samples} samples of {root} ({args.split}), GT ranges, reference pose, "
        f"{time.time() - start:.0f} s"
    )


if __name__ == "__main__":
    main()
