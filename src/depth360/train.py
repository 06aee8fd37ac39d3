"""What ``train.py`` runs: build everything from the Hydra config, fit, test, print the table."""

from __future__ import annotations

import logging
import math
import signal
import sys
import time

import hydra
import lightning as L
from lightning.pytorch.utilities.exceptions import SIGTERMException
from omegaconf import DictConfig, OmegaConf

from depth360 import CONF_DIR
from depth360.checkpointing import AtomicCheckpointIO, LatestCheckpoint, TrainingStopped
from depth360.config_checks import (
    ConfigError,
    check_ckpt_path,
    check_output_dir,
    check_run_dir_arg,
    check_types,
)
from depth360.data.io import DataError
from depth360.evaluation import run_test
from depth360.geometry import CameraRig
from depth360.metrics import format_table
from depth360.results import write_results
from depth360.utils.memory import reuse_freed_memory

log = logging.getLogger(__name__)

RIG_FIELDS = ("h_cam", "l_cam", "back_offset")


class ConfigInCheckpoint(L.Callback):
    """The run's resolved config in every checkpoint (``depth360_config``), for eval/predict/export."""

    def __init__(self, config: dict) -> None:
        self.config = config

    def on_save_checkpoint(self, trainer, pl_module, checkpoint) -> None:
        checkpoint["depth360_config"] = self.config


def _rig_dict(rig: CameraRig) -> dict:
    return {
        "h_cam": float(rig.h_cam),
        "l_cam": float(rig.l_cam),
        "back_offset": [float(x) for x in rig.back_offset],
    }


def _same_rig(a: dict, b: dict) -> bool:
    flat = lambda r: [float(r["h_cam"]), float(r["l_cam"]), *map(float, r["back_offset"])]  # noqa: E731
    return all(math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12) for x, y in zip(flat(a), flat(b)))


class RigFromData(L.Callback):
    """The module's camera rig comes from the data (``dataset.yaml``'s ``rig``) unless overridden.

    With ``model.rig`` set and different from the data's, ``mismatch="error"`` stops the run naming
    both; ``"warn"`` logs both and uses the override everywhere (velocity poses of the data too), so
    one rig drives J_pose's reference, J_lbl and the footprint.
    """

    def __init__(self, mismatch: str = "error") -> None:
        if mismatch not in ("error", "warn"):
            raise ValueError(f"rig_mismatch: expected 'error' or 'warn', got {mismatch!r}")
        self.mismatch = mismatch

    def setup(self, trainer, pl_module, stage: str) -> None:
        dm = trainer.datamodule
        data = dm.dataset_rig() if dm is not None and hasattr(dm, "dataset_rig") else None
        if data is None or not hasattr(pl_module, "rig"):
            return
        where, data_rig = data
        data_dict = _rig_dict(data_rig)
        explicit = pl_module.hparams.get("rig")
        if explicit:
            override = _rig_dict(CameraRig(**dict(explicit)))
            if _same_rig(override, data_dict):
                return
            msg = f"model.rig {override} differs from the data's rig {data_dict} ({where}, field 'rig')"
            if self.mismatch == "error":
                raise DataError(
                    f"{msg}; remove the model.rig override to use the data's rig, fix dataset.yaml, or "
                    "set rig_mismatch=warn to train with the override"
                )
            log.warning("%s; rig_mismatch=warn: using model.rig for the model and the data", msg)
            dm.set_rig(CameraRig(**dict(explicit)))
            return
        rig = data_rig
        pl_module.rig = rig
        for name in ("T_fb", "T_rf", "T_rb"):
            setattr(pl_module, name, getattr(rig, name)().to(getattr(pl_module, name)))
        pl_module.hparams["rig"] = data_dict  # checkpoints carry the rig the model was trained with
        log.info("rig from the data (%s): %s", where, data_dict)


class SkippedAtSetup(L.Callback):
    """The number of samples ``data.on_error=skip`` dropped at setup, on every dashboard."""

    def __init__(self, loggers: list) -> None:
        self.loggers = loggers

    def on_fit_start(self, trainer, pl_module) -> None:
        dm = trainer.datamodule
        entries = dm.skipped() if dm is not None and hasattr(dm, "skipped") else []
        for lg in self.loggers:
            lg.log_metrics({"data/skipped_at_setup": float(len(entries))}, step=0)
            if entries and hasattr(lg, "log_text"):  # W&B: the list itself, file and reason
                rows = [list(e.rsplit(": ", 1)) if ": " in e else [e, ""] for e in entries]
                lg.log_text(key="data/skipped_at_setup_samples", columns=["file", "reason"], data=rows)


def _instantiate_group(cfg: DictConfig | None) -> list:
    if not cfg:
        return []
    return [hydra.utils.instantiate(c, _convert_="all") for c in cfg.values() if c is not None]


def run(cfg: DictConfig) -> float | None:
    """Fit and test as configured; returns the optimised metric (for sweepers) when available.

    Config and data errors end the process with their one-line message (exit status 2), not a
    traceback: they name the key or file and what was expected.
    """
    try:
        results = run_and_collect(cfg)
    except (ConfigError, DataError) as exc:
        log.error("%s", exc)
        print(f"depth360.train: error: {exc}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None
    monitor = cfg.get("optimized_metric")
    return results.get(monitor) if monitor else None


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="train")
def _main(cfg: DictConfig) -> float | None:
    return run(cfg)


def main() -> None:
    """``depth360-train [+experiment=<name>] [key=value ...]`` (also ``python train.py`` in a checkout)."""
    try:
        check_run_dir_arg(sys.argv[1:])  # Hydra creates it before the job starts, with a traceback
    except ConfigError as exc:
        print(f"depth360.train: error: {exc}", file=sys.stderr)
        sys.exit(2)
    _main()


def run_and_collect(cfg: DictConfig) -> dict[str, float]:
    """Fit and test as configured; returns every final metric (train/val callback metrics, test)."""
    start = time.time()
    # Config errors name the key before anything is built.
    check_types(cfg)
    check_output_dir(cfg.paths.output_dir)
    check_ckpt_path(cfg.get("ckpt_path"))
    if cfg.get("reuse_freed_memory", True):
        reuse_freed_memory()  # before the first step's tensors: no page faults on every step
    L.seed_everything(cfg.seed, workers=True)
    datamodule = hydra.utils.instantiate(cfg.data, _convert_="all")
    model = hydra.utils.instantiate(cfg.model, _convert_="all")
    loggers = _instantiate_group(cfg.get("logger"))
    resolved = OmegaConf.to_container(cfg, resolve=True)
    callbacks: list = [
        *_instantiate_group(cfg.get("callbacks")),
        ConfigInCheckpoint(resolved),
        RigFromData(cfg.get("rig_mismatch", "error")),
        SkippedAtSetup(loggers),
    ]
    plugins = [hydra.utils.instantiate(p) for p in (cfg.trainer.get("plugins") or [])]
    if not any(isinstance(p, AtomicCheckpointIO) for p in plugins):
        plugins.append(AtomicCheckpointIO())  # checkpoints: temporary file, then rename
    trainer = hydra.utils.instantiate(
        cfg.trainer, logger=loggers or False, callbacks=callbacks, plugins=plugins, _convert_="all"
    )
    for lg in loggers:
        lg.log_hyperparams(resolved)  # the whole config, on every dashboard
    try:
        trainer.fit(model, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
    except SIGTERMException:  # Lightning's own stop on SIGTERM (after LatestCheckpoint saved the step)
        latest = next((c for c in trainer.callbacks if isinstance(c, LatestCheckpoint)), None)
        path = latest.last_model_path if latest is not None else None
        stop = TrainingStopped("SIGTERM", int(signal.SIGTERM), trainer.global_step, path or None)
        print(f"\n[depth360] {stop.message}", flush=True)
        raise stop from None
    except TrainingStopped as stop:
        print(f"\n[depth360] {stop.message}", flush=True)
        raise
    results: dict[str, float] = {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1}
    if cfg.get("test", True):
        ckpt = None
        if cfg.get("test_ckpt", "best") == "best" and trainer.checkpoint_callback is not None:
            best = getattr(trainer.checkpoint_callback, "best_model_path", "")
            ckpt = best or None
        if ckpt is None and not trainer.fast_dev_run:
            log.info("no best checkpoint; testing the final weights")
        results.update(run_test(trainer, model, datamodule, ckpt))
        table = format_table(results)
        print(
            f"\nDepth360 test results ({cfg.task_name}, {time.time() - start:.0f} s):\n{table}\n", flush=True
        )
    results["time/wall_s"] = time.time() - start
    skipped = datamodule.skipped() if hasattr(datamodule, "skipped") else []
    results["data/skipped_at_setup"] = float(len(skipped))
    write_results(cfg, results, skipped)
    return results
