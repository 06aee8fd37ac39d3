"""Input | GT range | predicted range of checkpoints on held-out frames, coloured the same way.

    python scripts/make_depth_figure.py --out docs/figures/ladder.png \
        --run "a: oracle pose=runs/rung_a" --run "b: learned pose=runs/rung_b" ... \
        [--frames sim:test_000:40 real:test_001:60]

Each ``--run`` is ``label=<run dir or .ckpt>`` (a run dir uses its ``checkpoints/last.ckpt``). Each
``--frames`` entry is ``<domain>:<sequence>:<frame index>`` of the built-in data of ``--preset``
(default ``ladder``): ``sim`` (the clean domain's sequences, presets that write them, e.g. ``ladder``),
``real`` (the sensor-effects domain's sequences) or ``pairs`` (the simulator image/depth pairs of
J_depth, every preset; e.g. ``--preset default --frames pairs:test_000:40 real:test_001:40`` for the
default job). Every panel is log range (distance along the ray) on one colour scale per frame (the
GT's 2nd-98th percentile), black outside the mask M; each prediction is shown median-scaled to the
GT (as the † rows are evaluated) with its per-frame median-scaled range Abs-Rel in the title, and the
constant prediction's beside it.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from _figures import labelled_runs, save

from depth360.data import GSSequenceDataset, SimPairsDataset


def _test_set(root: Path, domain: str, lens: int) -> tuple[object, list[str]]:
    """A domain's test split and the sequence (environment) name of each of its items."""
    if domain == "pairs":
        ds = SimPairsDataset(root, "test", (lens, lens))
        return ds, [rgb.parent.parent.name for rgb, *_ in ds.items]
    ds = GSSequenceDataset(root, "test", (lens, lens), mode="eval")
    return ds, [ds.sequences[s].name for s, _ in ds.index]


def _frames(roots: dict[str, Path | None], specs: list[str], lens: int) -> list[tuple[str, dict]]:
    """The held-out frames ``<domain>:<sequence>:<index>`` as ``target``, ``range`` and ``mask``;
    each domain's test split is opened (and its files verified) once."""
    sets: dict[str, tuple[object, list[str]]] = {}
    out = []
    for spec in specs:
        domain, seq, frame = spec.split(":")
        if roots.get(domain) is None:
            raise SystemExit(
                f"--frames {spec}: this preset has no {domain!r} data (have: "
                f"{', '.join(k for k, v in roots.items() if v is not None)})"
            )
        if domain not in sets:
            sets[domain] = _test_set(roots[domain], domain, lens)
        ds, names = sets[domain]
        hits = [k for k, n in enumerate(names) if n == seq]
        if int(frame) >= len(hits):
            raise SystemExit(f"--frames {spec}: {domain} test sequence {seq!r} has {len(hits)} frames")
        item = ds[hits[int(frame)]]
        if domain == "pairs":
            item = {**item, "target": item["image"]}
        out.append((f"{domain} {seq} #{frame}", item))
    return out


def _spherical(x: torch.Tensor) -> np.ndarray:
    """``(L, C, h, w)`` -> ``(h, L w, C)`` numpy."""
    return torch.cat(list(x), dim=-1).permute(1, 2, 0).numpy()


def show(ax, rng: torch.Tensor, mask: torch.Tensor, limits: tuple[float, float], label: str) -> None:
    """Log range ``(L, h, w)`` side by side, NaN (blank) outside ``mask``, on the colour scale ``limits``."""
    img = np.where(_spherical(mask[:, None])[..., 0], _spherical(rng[:, None].log())[..., 0], np.nan)
    ax.imshow(img, cmap="turbo", vmin=limits[0], vmax=limits[1], interpolation="nearest")
    ax.set_title(label, fontsize=7)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", action="append", required=True, help="label=<run dir or checkpoint>")
    ap.add_argument("--frames", nargs="+", default=["sim:test_000:40", "real:test_001:40"])
    ap.add_argument("--preset", default="ladder", help="the built-in preset the frames come from")
    ap.add_argument("--lens", type=int, default=128)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cache-dir", default=os.environ.get("DEPTH360_CACHE", "data_cache"))
    args = ap.parse_args()
    from depth360.sim import ensure_builtin

    paths = ensure_builtin(args.preset, cache_dir=args.cache_dir)
    roots = {"sim": paths.gs_sim_root, "real": paths.gs_root, "pairs": paths.pairs_root}
    runs = labelled_runs(args.run)
    frames = _frames(roots, args.frames, args.lens)
    cols = 2 + len(runs)
    fig, axes = plt.subplots(len(frames), cols, figsize=(3.2 * cols, 1.9 * len(frames)), squeeze=False)
    for row, (title, item) in enumerate(frames):
        gt, mask = item["range"][:, 0], item["mask"][:, 0] & (item["range"][:, 0] > 0)
        vals = gt[mask].log()
        lo, hi = float(vals.quantile(0.02)), float(vals.quantile(0.98))
        const = float(gt[mask].median())
        const_err = float(((const - gt[mask]).abs() / gt[mask]).mean())

        axes[row, 0].imshow(_spherical(item["target"]))
        axes[row, 0].set_title(f"input ({title})", fontsize=7)
        show(axes[row, 1], gt, mask, (lo, hi), f"GT range (constant: Abs-Rel {const_err:.2f})")
        for k, (label, model) in enumerate(runs):
            size = model.lens_size
            image = torch.nn.functional.interpolate(item["target"], size, mode="area")
            with torch.no_grad():
                rng = model.predict_eval_views(image[None])[0][0, :, 0]
            rng = torch.nn.functional.interpolate(rng[:, None], gt.shape[-2:], mode="nearest")[:, 0]
            rng = rng * (gt[mask].median() / rng[mask].median())
            err = float(((rng[mask] - gt[mask]).abs() / gt[mask]).mean())
            show(axes[row, 2 + k], rng, mask, (lo, hi), f"{label} (Abs-Rel {err:.2f})")
    for ax in axes.flat:
        ax.axis("off")
    save(fig, args.out)


if __name__ == "__main__":
    main()
