"""What ``train.py`` runs: build everything from the Hydra config, fit, test, print the table."""

from __future__ import annotations

import logging
import time

import hydra
import lightning as L
from omegaconf import DictConfig, OmegaConf

from depth360.metrics import format_table
from depth360.results import write_results

log = logging.getLogger(__name__)


class ConfigInCheckpoint(L.Callback):
    """The run's resolved config in every checkpoint (``depth360_config``), for eval/predict/export."""

    def __init__(self, config: dict) -> None:
        self.config = config

    def on_save_checkpoint(self, trainer, pl_module, checkpoint) -> None:
        checkpoint["depth360_config"] = self.config


def _instantiate_group(cfg: DictConfig | None) -> list:
    if not cfg:
        return []
    return [hydra.utils.instantiate(c, _convert_="all") for c in cfg.values() if c is not None]


def run(cfg: DictConfig) -> float | None:
    """Fit and test as configured; returns the optimised metric (for sweepers) when available."""
    results = run_and_collect(cfg)
    monitor = cfg.get("optimized_metric")
    return results.get(monitor) if monitor else None


def run_and_collect(cfg: DictConfig) -> dict[str, float]:
    """Fit and test as configured; returns every final metric (train/val callback metrics, test)."""
    start = time.time()
    L.seed_everything(cfg.seed, workers=True)
    datamodule = hydra.utils.instantiate(cfg.data, _convert_="all")
    model = hydra.utils.instantiate(cfg.model, _convert_="all")
    loggers = _instantiate_group(cfg.get("logger"))
    resolved = OmegaConf.to_container(cfg, resolve=True)
    callbacks = [*_instantiate_group(cfg.get("callbacks")), ConfigInCheckpoint(resolved)]
    trainer = hydra.utils.instantiate(
        cfg.trainer, logger=loggers or False, callbacks=callbacks, _convert_="all"
    )
    for lg in loggers:
        lg.log_hyperparams(resolved)  # the whole config, on every dashboard
    trainer.fit(model, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
    results: dict[str, float] = {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1}
    if cfg.get("test", True):
        ckpt = None
        if cfg.get("test_ckpt", "best") == "best" and trainer.checkpoint_callback is not None:
            best = getattr(trainer.checkpoint_callback, "best_model_path", "")
            ckpt = best or None
        if ckpt is None and not trainer.fast_dev_run:
            log.info("no best checkpoint; testing the final weights")
        trainer.test(model, datamodule=datamodule, ckpt_path=ckpt)
        results.update(getattr(model, "test_results", {}) or {})
        table = format_table(results)
        print(
            f"\nDepth360 test results ({cfg.task_name}, {time.time() - start:.0f} s):\n{table}\n", flush=True
        )
    results["time/wall_s"] = time.time() - start
    write_results(cfg, results)
    return results
