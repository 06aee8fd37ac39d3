"""A run's final results on disk (``<run dir>/results.json``) and on the dashboards.

``train.py``'s job calls :func:`write_results` once at the end; ``sweeps/collect.py`` reads the files of
a multirun back into one table. The file is self-describing, so the table needs nothing else::

    {"task_name": "ablation_wo_jlbl", "experiment": "ablation_wo_jlbl", "seed": 0,
     "report": {"table": "I", "row": "-- wo J_lbl", "median_scaled": false, "eval_set": "sim", ...},
     "optimized_metric": "test/sim/abs_rel", "objective": 0.23,
     "table_metrics": {"abs_rel": 0.23, "sq_rel": ..., ...},   # the row's evaluation mode
     "view_metrics": {"oracle": {...}, "constant": {...}, "z80": {...}, "z": {...}},  # same set, mode
     "wall_s": 812.4, "metrics": {every final metric}, "overrides": [...], "output_dir": "..."}

``report`` is the experiment's top-level ``report`` block (conf/experiment/README.md); without one the
run is reported raw (not median scaled) on the ``sim`` test set under its task name.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from depth360.metrics import DEPTH_METRICS

log = logging.getLogger(__name__)

RESULTS_FILE = "results.json"
DEFAULT_REPORT = {"table": None, "row": None, "median_scaled": False, "eval_set": "sim", "order": None}


def report_of(cfg: DictConfig | Mapping) -> dict[str, Any]:
    """The run's ``report`` block with defaults filled in (row defaults to the task name)."""
    raw = cfg.get("report") if hasattr(cfg, "get") else None
    if raw is not None and OmegaConf.is_config(raw):
        raw = OmegaConf.to_container(raw, resolve=True)
    report = {**DEFAULT_REPORT, **dict(raw or {})}
    if report["row"] is None:
        report["row"] = str(cfg.get("task_name", "run"))
    report["median_scaled"] = bool(report["median_scaled"])
    return report


#: Views besides the headline that the tables carry: the reference rows and the secondary Z metrics.
TABLE_VIEWS = ("oracle", "constant", "z80", "z")


def table_metrics(
    results: Mapping[str, float], report: Mapping[str, Any], view: str | None = None
) -> dict[str, float]:
    """The depth metrics of the row's evaluation set and mode: ``{"abs_rel": ..., ...}``.

    ``view``: None for the headline (range on fisheye sets), else one of :data:`TABLE_VIEWS`
    (``oracle`` / ``constant``: the reference rows computed on the same set, same mode).
    """
    suffix = "_ms" if report.get("median_scaled") else ""
    prefix = f"test/{report.get('eval_set', 'sim')}/" + (f"{view}/" if view else "")
    return {m: float(results[prefix + m + suffix]) for m in DEPTH_METRICS if prefix + m + suffix in results}


def _experiment_choice() -> str | None:
    """``+experiment=<name>`` of the running Hydra job (None outside the CLI, e.g. in-process tests)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return HydraConfig.get().runtime.choices.get("experiment")
    except Exception:  # no Hydra job: the record still has the task name
        pass
    return None


def _overrides() -> list[str]:
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return list(HydraConfig.get().overrides.task)
    except Exception:  # no Hydra job
        pass
    return []


def _is_rank_zero() -> bool:
    from lightning.pytorch.utilities import rank_zero_only

    rank = getattr(rank_zero_only, "rank", None)
    if rank is None:
        rank = int(os.environ.get("RANK", os.environ.get("LOCAL_RANK", 0)))
    return rank == 0


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None  # JSON has no NaN


def skipped_record(entries: list[str] | None) -> dict[str, Any]:
    """``data_skipped`` of ``results.json``: every sample ``data.on_error=skip`` dropped, by reason."""
    from depth360.data.io import skip_summary

    entries = list(entries or [])
    return {"count": len(entries), "by_reason": skip_summary(entries), "samples": entries}


def build_record(
    cfg: DictConfig, results: Mapping[str, float], skipped: list[str] | None = None
) -> dict[str, Any]:
    """The content of ``results.json`` for a finished run (``skipped``: samples dropped at setup)."""
    report = report_of(cfg)
    metrics = {k: _finite(float(v)) for k, v in sorted(results.items())}
    monitor = cfg.get("optimized_metric")
    return {
        "task_name": str(cfg.get("task_name", "run")),
        "experiment": _experiment_choice(),
        "seed": cfg.get("seed"),
        "report": report,
        "optimized_metric": monitor,
        "objective": metrics.get(monitor) if monitor else None,
        "table_metrics": {k: _finite(v) for k, v in table_metrics(results, report).items()},
        "view_metrics": {
            view: {k: _finite(v) for k, v in table_metrics(results, report, view).items()}
            for view in TABLE_VIEWS
        },
        "wall_s": metrics.get("time/wall_s"),
        "metrics": metrics,
        "overrides": _overrides(),
        "output_dir": str(cfg.paths.output_dir),
        "data_skipped": skipped_record(skipped),
    }


def write_results(
    cfg: DictConfig, results: Mapping[str, float], skipped: list[str] | None = None
) -> Path | None:
    """Write ``<paths.output_dir>/results.json``, log the metrics table to W&B and close the W&B run.

    Rank 0 only; returns the file's path (None on the other ranks of a distributed run). Called once,
    at the end of ``depth360.train.run_and_collect``.
    """
    if not _is_rank_zero():
        return None
    record = build_record(cfg, results, skipped)
    out = Path(cfg.paths.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / RESULTS_FILE
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2, sort_keys=False) + "\n")
    tmp.replace(path)  # a collector never reads half a file
    log.info("results: %s", path)
    from depth360.dashboard import finish_wandb_run, log_results_table

    log_results_table(record)
    finish_wandb_run()
    return path


def read_results(path: str | Path) -> dict[str, Any]:
    """One ``results.json`` (a file or the run folder holding it)."""
    path = Path(path)
    if path.is_dir():
        path = path / RESULTS_FILE
    return json.loads(path.read_text())


__all__ = ["RESULTS_FILE", "build_record", "read_results", "report_of", "table_metrics", "write_results"]
