"""Every row of Table I is an experiment config (conf/experiment/) that runs as documented.

``python train.py +experiment=<row> trainer.fast_dev_run=true`` for each row (in-process, tiny data),
checking that the row's switches reach the module (which loss terms are trained, which networks
are built, which evaluation mode the row reports), and the ``paper_<row>`` variants composed:
the row's content plus the paper's schedule, nothing else.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import hydra
import pytest
from helpers import CONF, TINY, compose_train, run_train
from omegaconf import OmegaConf

#: Table I, in the paper's order.
ROWS = [
    "monodepth2_half_sphere",
    "monodepth2_half_sphere_sgt",
    "alhashim",
    "full",
    "ablation_wo_jdepth",
    "ablation_wo_cam_model",
    "ablation_wo_jlbl",
    "ablation_wo_jfcl",
    "ablation_wo_blending",
    "ablation_wo_jpose",
]
PAPER = [f"paper_{r}" for r in ROWS]
ALL_TERMS = {"J_bimg", "J_depth", "J_fcl", "J_lbl", "J_pose", "J_sm"}
#: The loss terms each row trains (what training_step logs as train/J_*).
TERMS = {
    "monodepth2_half_sphere": {"J_bimg", "J_sm"},
    "monodepth2_half_sphere_sgt": {"J_bimg", "J_sm", "J_depth"},
    "alhashim": {"J_depth"},
    "full": ALL_TERMS,
    "ablation_wo_jdepth": ALL_TERMS - {"J_depth"},
    "ablation_wo_cam_model": ALL_TERMS,
    "ablation_wo_jlbl": ALL_TERMS - {"J_lbl"},
    "ablation_wo_jfcl": ALL_TERMS - {"J_fcl"},
    "ablation_wo_blending": ALL_TERMS,
    "ablation_wo_jpose": ALL_TERMS - {"J_pose"},
}
#: Table I's † rows (median scaled) and ‡ rows (half-sphere camera).
MEDIAN_SCALED = {"monodepth2_half_sphere", "ablation_wo_jdepth"}
HALF_SPHERE = {"monodepth2_half_sphere", "monodepth2_half_sphere_sgt", "alhashim", "ablation_wo_cam_model"}
#: What a paper_<row> variant changes (the paper's schedule, §IV-A), with its values.
PAPER_SCHEDULE = {
    "data.lens_size": [128, 128],
    "data.batch_size_real": 12,
    "data.batch_size_sim": 12,
    "model.optim.lr": 1.0e-4,
    "model.optim.step_size": None,
    "trainer.max_epochs": 40,
    "trainer.max_steps": -1,
    "trainer.val_check_interval": 1.0,
    "trainer.check_val_every_n_epoch": 1,
}
#: Fewer test images per fast_dev_run batch than TINY (the checks here are about wiring, not values).
FAST = [*TINY, "data.eval_batch_size=2", "trainer.fast_dev_run=true"]


def _experiment_files() -> set[str]:
    return {p.stem for p in (CONF / "experiment").glob("*.yaml")}


def test_every_row_and_paper_variant_has_a_file_and_a_readme_line():
    files = _experiment_files()
    assert set(ROWS) | set(PAPER) <= files
    readme = (CONF / "experiment" / "README.md").read_text()
    for name in ROWS + PAPER:
        assert re.search(rf"`{name}`", readme), f"conf/experiment/README.md does not list {name}"


def test_table_rows_are_exactly_the_configs_with_a_report():
    """No stray row: the experiments reporting to Table I are the rows and their paper_ variants."""
    table1 = set()
    for name in sorted(_experiment_files()):
        if name.startswith("_"):
            continue
        cfg = compose_train([f"+experiment={name}"], Path("/nonexistent"))
        if OmegaConf.select(cfg, "report.table") == "I":
            table1.add(name)
    assert table1 == set(ROWS) | set(PAPER)


@pytest.mark.parametrize("name", ROWS)
def test_row_evaluation_mode_and_networks(name, tmp_path):
    """The † rows report and monitor median-scaled metrics; the ‡ rows build no camera network."""
    cfg = compose_train([f"+experiment={name}"], tmp_path)
    ms = name in MEDIAN_SCALED
    assert cfg.task_name == name
    assert cfg.report.median_scaled is ms
    assert cfg.report.row and cfg.report.eval_set == "sim"
    assert cfg.report.order == ROWS.index(name)
    suffix = "_ms" if ms else ""
    assert cfg.optimized_metric == f"test/sim/abs_rel{suffix}"
    assert cfg.callbacks.model_checkpoint.monitor == f"val/sim/abs_rel{suffix}"
    assert ("sim" in cfg.data.train_sources) is (cfg.loss.depth is True)
    assert ("real" in cfg.data.train_sources) is (name != "alhashim")
    model = hydra.utils.instantiate(cfg.model, _convert_="all")
    assert (not list(model.camera.parameters())) is (name in HALF_SPHERE)
    assert model.camera_cfg.model == ("half_sphere" if name in HALF_SPHERE else "learned")
    assert (model.pose_net is None) is (name == "alhashim")
    blending = name not in {"monodepth2_half_sphere", "monodepth2_half_sphere_sgt", "ablation_wo_blending"}
    if name != "alhashim":  # no photometric term to blend
        assert model.source_lenses(0) == ([0, 1] if blending else [0])
    assert model.loss_cfg.automask is name.startswith("monodepth2")


@pytest.mark.parametrize("name", ROWS + PAPER)
def test_experiment_runs(name, sim_cache, tmp_path):
    if name.startswith("paper_"):
        _check_paper_variant(name, tmp_path)
        return
    results = run_train([*FAST, f"+experiment={name}"], tmp_path, sim_cache)
    trained = {k.split("/", 1)[1] for k in results if k.startswith("train/J_")}
    assert trained == TERMS[name]
    cfg = compose_train([f"+experiment={name}"], tmp_path)
    for key in (cfg.optimized_metric, "test/sim/abs_rel", "test/sim/abs_rel_ms", "test/real/abs_rel"):
        assert math.isfinite(results[key]), key
    has_camera_error = any(k.startswith("test/sim/camera/") for k in results)
    assert has_camera_error is (name not in HALF_SPHERE)


def _check_paper_variant(name: str, tmp_path: Path) -> None:
    paper = compose_train([f"+experiment={name}"], tmp_path)
    row = compose_train([f"+experiment={name.removeprefix('paper_')}"], tmp_path)
    for key, value in PAPER_SCHEDULE.items():
        got = OmegaConf.select(paper, key)
        got = OmegaConf.to_container(got) if OmegaConf.is_config(got) else got
        assert got == value, f"{name}: {key} = {got}, expected {value}"
    assert paper.model.lens_size == [128, 128]  # the networks follow the data
    assert paper.task_name == name
    # Nothing but the schedule (and the task name) differs from the row.
    a, b = OmegaConf.to_container(paper), OmegaConf.to_container(row)
    a.pop("task_name"), b.pop("task_name")
    for key in PAPER_SCHEDULE:
        *parents, leaf = key.split(".")
        for d in (a, b):
            for p in parents:
                d = d[p]
            d.pop(leaf)
    assert a == b
