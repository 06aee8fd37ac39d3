"""``python -m depth360.eval ckpt=<file> [data=<group>] [key=value ...]``: the metric table of a checkpoint.

The model comes from the checkpoint (:func:`depth360.inference.load_model`), the data from the ``data``
config group (``builtin``, ``gs``, the KITTI ones, ...; any datamodule the module's test loop takes),
and the numbers from the module's own test loop through ``trainer.test(model, datamodule)``: depth
metrics without and with median scaling, on floor pixels where the data have floor masks, the learned
camera's ray-angle error where the true camera is known, ATE for pose test sets. So they are the
numbers ``train.py`` prints for the same weights and data.

``exported=<file.onnx | file.pt>`` takes the predictions from an export of the checkpoint
(:mod:`depth360.exported`; e.g. an int8 ONNX file) instead of its networks. ``evaluation.*``
overrides the checkpoint's evaluation settings (``min_depth``, ``max_depth``, ``median_scaling``,
``camera_error_size``), ``camera.*`` its settings that do not change the weights
(``flip_average_at_eval``). ``data_from_checkpoint=true`` takes the data config of the training run
instead of the ``data`` group. The table is printed and written, with every metric, to
``results.md`` / ``results.json`` in ``out`` (default: the checkpoint's folder).
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import hydra
import lightning as L
from omegaconf import DictConfig, OmegaConf, open_dict

from depth360.evaluation import run_test
from depth360.exported import ExportedViews
from depth360.inference import CONF_DIR, checkpoint_path, checkpoint_run_config, load_model
from depth360.metrics import format_table

log = logging.getLogger(__name__)


def data_config(cfg: DictConfig, ckpt: Path, lens_size: tuple[int, int]) -> DictConfig:
    """The datamodule config: the ``data`` group (or the run's), at the model's lens size."""
    if cfg.get("data_from_checkpoint"):
        run_cfg = checkpoint_run_config(ckpt)
        if run_cfg is None:
            raise FileNotFoundError(
                f"data_from_checkpoint: no run config found for {ckpt} (looked for the checkpoint's "
                "depth360_config, <run>/.hydra/config.yaml and <run>/csv/version_*/hparams.yaml); "
                "choose the data with data=<group> instead"
            )
        data = run_cfg.data
    else:
        data = cfg.data
    data = OmegaConf.create(OmegaConf.to_container(data, resolve=True))
    if "_target_" not in data:
        raise ValueError("data: expected a datamodule config with a _target_ (a conf/data group)")
    if "lens_size" in data and tuple(data.lens_size) != tuple(lens_size):
        log.info(
            "data.lens_size %s -> %s (the checkpoint's input size)", list(data.lens_size), list(lens_size)
        )
        with open_dict(data):
            data.lens_size = list(lens_size)
    return data


def write_results(out: Path, results: dict[str, float], table: str, meta: dict[str, Any]) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    md = out / "results.md"
    md.write_text(
        f"# Depth360 evaluation\n\n- checkpoint: `{meta['checkpoint']}`\n"
        f"- data: `{meta['data']['_target_']}`\n"
        f"- evaluation: `{json.dumps(meta['evaluation'])}`\n\n{table}\n"
    )
    js = out / "results.json"
    js.write_text(json.dumps({**meta, "metrics": results}, indent=2, default=str))
    return [md, js]


def run(cfg: DictConfig) -> dict[str, float]:
    """Evaluate as configured; returns the metrics (``test/<set>/<metric>``)."""
    start = time.time()
    ckpt = checkpoint_path(cfg.ckpt)
    evaluation = OmegaConf.to_container(cfg.evaluation, resolve=True) if cfg.get("evaluation") else None
    camera = OmegaConf.to_container(cfg.camera, resolve=True) if cfg.get("camera") else None
    model = load_model(ckpt, evaluation=evaluation, camera=camera)
    if cfg.get("exported"):
        # The test loop's predictions come from the deployed file; everything else is the module's.
        model.predict_eval_views = ExportedViews(str(cfg.exported), model, cfg.get("threads"))
    data = data_config(cfg, ckpt, model.lens_size)
    L.seed_everything(cfg.seed, workers=True)
    datamodule = hydra.utils.instantiate(data, _convert_="all")
    trainer = hydra.utils.instantiate(cfg.trainer, logger=False, callbacks=[], _convert_="all")
    results = run_test(trainer, model, datamodule, verbose=False)
    if not results:
        raise RuntimeError(f"data: the test sets of {data._target_} produced no metrics (no test data?)")
    table = format_table(results)
    out = Path(str(cfg.out)).expanduser() if cfg.get("out") else ckpt.parent
    meta = {
        "checkpoint": str(ckpt),
        "data": OmegaConf.to_container(data, resolve=True),
        "evaluation": {
            k: getattr(model.eval_cfg, k)
            for k in (
                "min_depth",
                "max_depth",
                "median_scaling",
                "camera_error_size",
                "z_max_angle_deg",
                "reference_rows",
            )
        },
        "flip_average_at_eval": model.camera_cfg.flip_average_at_eval,
        "exported": str(cfg.exported) if cfg.get("exported") else None,
        "wall_s": round(time.time() - start, 2),
    }
    files = write_results(out, results, table, meta)
    print(f"\nDepth360 evaluation of {ckpt} ({time.time() - start:.0f} s):\n{table}\n", flush=True)
    print(f"depth360.eval: wrote {', '.join(str(f) for f in files)}", flush=True)
    return results


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="eval")
def main(cfg: DictConfig) -> None:
    run(cfg)


if __name__ == "__main__":
    main()
