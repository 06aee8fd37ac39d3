"""``python -m depth360.sim preset=<name> out=<dir> [key=value ...]``: generate a simulator dataset."""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from depth360.sim.config import CONF_DIR


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from depth360.sim.generate import generate, tune_allocator

    tune_allocator()
    if not cfg.out:
        raise ValueError(
            "out: expected an output folder, e.g. `python -m depth360.sim preset=default out=/tmp/sim`"
        )
    paths = generate(cfg, cfg.out)
    print(f"depth360.sim: {cfg.name} -> {paths.root}")
    print(
        f"  gs (real):    {paths.gs_root}\n  pairs (sim):  {paths.pairs_root}\n"
        f"  kitti:        {paths.kitti_root}"
    )
    if paths.gs_sim_root is not None:
        print(f"  gs_sim:       {paths.gs_sim_root}")


if __name__ == "__main__":
    sys.exit(main())
