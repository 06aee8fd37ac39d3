"""Train (and test) Depth360: `python train.py [+experiment=<name>] [key=value ...]`."""

import sys

import hydra
from omegaconf import DictConfig

from depth360.train import run


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    return run(cfg)


if __name__ == "__main__":
    from depth360.config_checks import ConfigError, check_run_dir_arg

    try:
        check_run_dir_arg(sys.argv[1:])  # Hydra creates it before main(), with a traceback
    except ConfigError as exc:
        print(f"depth360.train: error: {exc}", file=sys.stderr)
        sys.exit(2)
    main()
