"""Where is the lens optimum for the depth and poses a job learned? (docs/lens.md, "Rung e")

    python scripts/lens_given_depth.py runs/<run> --start learned --steps 300
    python scripts/lens_given_depth.py runs/<run> --start initial --steps 300 --terms J_bimg

Loads ``<run>/checkpoints/last.ckpt`` of a run with a global lens (``camera=learned_global``), freezes
the depth and pose networks (eval mode: their test-time depth) and trains only the lens on the run's own
training data and objective (the real-sequence terms; J_depth does not depend on the camera), from the
lens the run learned (``learned``) or from the initial one (``initial``). Prints the median ray-angle
error of each lens against the simulator's true lenses every ``--every`` steps. If the lens walks away
from the truth with the depth held fixed, the learned depth's own lens optimum is off: the joint
optimum is a compromise of the two, not a lens J_bimg pins down by itself.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import hydra
import torch
from hydra.conf import HydraConf
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import setup_globals
from omegaconf import OmegaConf

from depth360.cameras.providers import GlobalCamera
from depth360.evaluation import true_lenses
from depth360.inference import load_model
from depth360.metrics import camera_errors
from depth360.utils.rng import seeded_rng


def run_config(run: Path):
    """The run's saved config, its ``${hydra:...}`` interpolations (``paths``: the run's cwd and output
    dir) resolved: outside ``train.py`` no Hydra app holds them. The output dir is the folder given, not
    the one ``.hydra/hydra.yaml`` recorded, so a run that was moved or copied still reads its own files."""
    cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    runtime = OmegaConf.load(run / ".hydra" / "hydra.yaml").hydra.runtime
    saved = {"hydra": {"runtime": {"cwd": runtime.cwd, "output_dir": str(run.resolve())}}}
    setup_globals()  # Hydra's own ``hydra:`` resolver, which reads HydraConfig
    HydraConfig.instance().set_config(OmegaConf.merge({"hydra": OmegaConf.structured(HydraConf)}, saved))
    return cfg


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a run folder (with .hydra/config.yaml and checkpoints/)")
    ap.add_argument("--start", choices=["learned", "initial"], default="learned")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--every", type=int, default=50)
    ap.add_argument("--terms", default=None, help="comma-separated terms of J to keep (default: all)")
    ap.add_argument("--cache-dir", default=None, help="data cache (default: $DEPTH360_CACHE or the run's)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = run_config(args.run)
    if args.cache_dir is not None:
        cfg.paths.cache_dir = args.cache_dir
    cfg.data.num_workers = 0
    model = load_model(args.run / "checkpoints" / "last.ckpt")
    if not isinstance(model.camera, GlobalCamera):
        raise ValueError(f"{args.run}: camera is {type(model.camera).__name__}; expected a global lens")
    for p in model.parameters():
        p.requires_grad_(False)
    logits = model.camera.logits
    logits.requires_grad_(True)
    if args.start == "initial":
        logits.data.zero_()  # the initial (mid-range) lens every learned camera starts from
    datamodule = hydra.utils.instantiate(cfg.data, _convert_="all")
    datamodule.prepare_data()
    datamodule.setup("fit")
    lenses = true_lenses(datamodule.val_sets, model.n_lenses)[0]
    if lenses is None:
        raise ValueError(f"{args.run}: the validation set has no true camera to compare the lens with")
    terms = set(args.terms.split(",")) if args.terms else None
    optim = cfg.model.optim
    opt = torch.optim.Adam([logits], lr=float(optim.lr) * float(optim.camera_lr_scale))

    def errors() -> str:
        with torch.no_grad():
            cams = model.camera(None, 1)
        return ", ".join(
            f"{camera_errors(c, lens)['ray_err_median_deg']:.2f}" for c, lens in zip(cams, lenses)
        )

    print(f"step 0: lens median error (front, back) {errors()} deg", flush=True)
    step, start = 0, time.time()
    while step < args.steps:
        for batch in datamodule.train_dataloader():
            with seeded_rng(torch.device("cpu"), int(cfg.seed), 0, step, 0):
                losses, _ = model.real_losses(batch["real"])
            if terms is not None:
                losses = {k: v for k, v in losses.items() if k in terms}
            total = model.objective(losses)
            opt.zero_grad()
            total.backward()
            opt.step()
            step += 1
            if step % args.every == 0 or step == args.steps:
                parts = " ".join(f"{k}={float(v):.4f}" for k, v in losses.items())
                print(f"step {step}: {errors()} deg; {parts} ({time.time() - start:.0f} s)", flush=True)
            if step >= args.steps:
                break


if __name__ == "__main__":
    main()
