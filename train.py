"""Train (and test) Depth360: `python train.py [+experiment=<name>] [key=value ...]`."""

import hydra
from omegaconf import DictConfig

from depth360.train import run


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    return run(cfg)


if __name__ == "__main__":
    main()
