"""Every row of Table I is an experiment config (conf/experiment/) that runs as documented.

The rows are found, not listed: every experiment whose ``report.table`` is ``I``
(:func:`depth360.experiments.table_rows`), so a new row is one yaml file. Each row runs as
``python train.py +experiment=<row> trainer.fast_dev_run=true`` (in-process, tiny data), checking that
its switches reach the module (which loss terms are trained, which networks are built, which
evaluation mode the row reports); the paper's rows are also checked against what the paper says they
are, and ``schedule=paper`` changes the schedule of a row and nothing else.
"""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path

import hydra
import pytest
from helpers import CONF, TINY, compose_train, run_train
from omegaconf import OmegaConf

from depth360.experiments import table_rows

ROOT = Path(__file__).resolve().parents[1]
#: The paper's Table I, in its order: each is a row here, in this relative order.
PAPER_ROWS = [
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
#: Table I as the experiments' report blocks define it.
ROWS = table_rows("I")
ALL_TERMS = {"J_bimg", "J_depth", "J_fcl", "J_lbl", "J_pose", "J_sm"}
#: The loss terms each of the paper's rows trains (what training_step logs as train/J_*).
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
#: What schedule=paper changes (the paper's schedule, §IV-A), with its values.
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
    "report.schedule": "paper",
}
#: Fewer test images per fast_dev_run batch than TINY (the checks here are about wiring, not values).
FAST = [*TINY, "data.eval_batch_size=2", "trainer.fast_dev_run=true"]


def expected_terms(cfg) -> set[str]:
    """The terms a config trains: its loss switches, on the sources that feed them."""
    real, sim = "real" in cfg.data.train_sources, "sim" in cfg.data.train_sources
    switches = {"J_bimg": "image", "J_fcl": "fcl", "J_lbl": "lbl", "J_pose": "pose", "J_sm": "smooth"}
    terms = {t for t, key in switches.items() if real and cfg.loss[key]}
    return terms | ({"J_depth"} if sim and cfg.loss.depth else set())


def check_row_config(name: str, cfg) -> None:
    """A row's composed config and the module it builds agree with its report block and switches."""
    ms = bool(cfg.report.median_scaled)
    assert cfg.task_name == name
    assert cfg.report.row and cfg.report.eval_set == "sim" and cfg.report.order is not None
    suffix = "_ms" if ms else ""
    assert cfg.optimized_metric == f"test/sim/abs_rel{suffix}"
    assert cfg.callbacks.model_checkpoint.monitor == f"val/sim/abs_rel{suffix}"
    assert ("sim" in cfg.data.train_sources) is (cfg.loss.depth is True)
    model = hydra.utils.instantiate(cfg.model, _convert_="all")
    half_sphere = cfg.camera.model == "half_sphere"
    assert (not list(model.camera.parameters())) is half_sphere
    photometric = cfg.loss.image or cfg.loss.pose
    assert (model.pose_net is None) is (not photometric)
    if cfg.loss.image:
        assert model.source_lenses(0) == ([0, 1] if cfg.loss.blending else [0])
    if name in PAPER_ROWS:  # what the paper says the row is
        assert ms is (name in MEDIAN_SCALED) and half_sphere is (name in HALF_SPHERE)
        assert expected_terms(cfg) == TERMS[name]
        assert ("real" in cfg.data.train_sources) is (name != "alhashim")
        assert model.camera_cfg.model == ("half_sphere" if name in HALF_SPHERE else "learned")
        assert model.loss_cfg.automask is name.startswith("monodepth2")
        no_blending = {"monodepth2_half_sphere", "monodepth2_half_sphere_sgt", "ablation_wo_blending"}
        assert cfg.loss.blending is (name not in no_blending) or name == "alhashim"


def check_row_runs(name: str, tmp_path: Path, sim_cache: Path) -> dict[str, float]:
    """``+experiment=<name> trainer.fast_dev_run=true`` trains the row's terms and tests every set."""
    results = run_train([*FAST, f"+experiment={name}"], tmp_path, sim_cache)
    cfg = compose_train([f"+experiment={name}"], tmp_path)
    trained = {k.split("/", 1)[1] for k in results if k.startswith("train/J_")}
    assert trained == expected_terms(cfg)
    for key in (cfg.optimized_metric, "test/sim/abs_rel", "test/sim/abs_rel_ms", "test/real/abs_rel"):
        assert math.isfinite(results[key]), key
    has_camera_error = any(k.startswith("test/sim/camera/") for k in results)
    assert has_camera_error is (cfg.camera.model != "half_sphere")
    return results


def test_the_papers_rows_are_table1_rows_in_the_papers_order():
    assert [r for r in ROWS if r in PAPER_ROWS] == PAPER_ROWS
    orders = [compose_train([f"+experiment={r}"], Path("/nonexistent")).report.order for r in ROWS]
    assert len(set(orders)) == len(orders), f"rows sharing a report.order: {dict(zip(ROWS, orders))}"


def test_every_paper_row_has_a_readme_line():
    readme = (CONF / "experiment" / "README.md").read_text()
    for name in PAPER_ROWS:
        assert re.search(rf"`{name}`", readme), f"conf/experiment/README.md does not list {name}"


@pytest.mark.parametrize("name", ROWS)
def test_row_evaluation_mode_and_networks(name, tmp_path):
    """The † rows report and monitor median-scaled metrics; the ‡ rows build no camera network."""
    check_row_config(name, compose_train([f"+experiment={name}"], tmp_path))


@pytest.mark.parametrize("name", ROWS)
def test_experiment_runs(name, sim_cache, tmp_path):
    check_row_runs(name, tmp_path, sim_cache)


@pytest.mark.parametrize("name", PAPER_ROWS)
def test_paper_schedule_changes_the_schedule_only(name, tmp_path):
    paper = compose_train([f"+experiment={name}", "schedule=paper"], tmp_path)
    row = compose_train([f"+experiment={name}"], tmp_path)
    for key, value in PAPER_SCHEDULE.items():
        got = OmegaConf.select(paper, key)
        got = OmegaConf.to_container(got) if OmegaConf.is_config(got) else got
        assert got == value, f"{name}: {key} = {got}, expected {value}"
    assert paper.model.lens_size == [128, 128]  # the networks follow the data
    assert paper.task_name == name and row.report.schedule == "cpu"
    a, b = OmegaConf.to_container(paper), OmegaConf.to_container(row)
    for key in PAPER_SCHEDULE:
        *parents, leaf = key.split(".")
        for d in (a, b):
            for p in parents:
                d = d[p]
            d.pop(leaf)
    assert a == b


#: What schedule=ladder sets: the setting of the self-supervision ladder's rung d.
LADDER_SCHEDULE = [
    "data.builtin.preset",
    "data.lens_size",
    "data.batch_size_real",
    "data.n_g",
    "data.source_frames",
    "model.pose_input_scale",
    "model.optim.lr",
    "model.optim.pose_warmup_steps",
    "model.optim.camera_warmup_steps",
    "model.optim.camera_lr_scale",
    "loss.automask",
    "loss.image_scales",
    "trainer.max_steps",
    "trainer.val_check_interval",
]


def test_ladder_schedule_is_rung_ds_setting(tmp_path):
    """``+experiment=full camera=learned_global schedule=ladder`` (rung e at the ladder's setting) trains
    as rung d does, and differs from the CPU-sized row only in the schedule's keys."""
    ladder = compose_train(["+experiment=full", "camera=learned_global", "schedule=ladder"], tmp_path)
    rung_d = compose_train(["+experiment=selfsup_learned_camera"], tmp_path)
    row = compose_train(["+experiment=full", "camera=learned_global"], tmp_path)
    for key in LADDER_SCHEDULE:
        got, want = (OmegaConf.select(c, key) for c in (ladder, rung_d))
        got, want = (OmegaConf.to_container(v) if OmegaConf.is_config(v) else v for v in (got, want))
        assert got == want, f"{key}: schedule=ladder gives {got}, rung d has {want}"
    assert ladder.data.batch_size_sim == ladder.data.batch_size_real  # the simulator pairs: as many
    assert ladder.model.lens_size == [128, 128] and ladder.report.schedule == "ladder"
    a, b = OmegaConf.to_container(ladder), OmegaConf.to_container(row)
    for key in [*LADDER_SCHEDULE, "data.batch_size_sim", "report.schedule"]:
        *parents, leaf = key.split(".")
        for d in (a, b):
            for p in parents:
                d = d[p]
            d.pop(leaf)
    assert a == b


NEW_ROW = "zz_test_new_row"


@pytest.fixture
def new_row_file():
    """A Table I row that exists only for this test: one yaml file with a report block."""
    path = CONF / "experiment" / f"{NEW_ROW}.yaml"
    path.write_text(
        "# @package _global_\n"
        "defaults:\n  - full\n  - _self_\n"
        f"task_name: {NEW_ROW}\n"
        "loss:\n  smooth: false\n"
        'report:\n  row: "-- wo J_sm (test row)"\n  order: 99\n'
    )
    try:
        yield NEW_ROW
    finally:
        path.unlink()


def test_a_new_row_is_one_yaml(new_row_file, sim_cache, tmp_path):
    """Adding the file is all it takes: the experiment tests' row list, the multirun script, the W&B
    sweep and the collector find it and it runs as a row."""
    import importlib.util

    assert table_rows("I")[-1] == new_row_file  # what ROWS (the parametrised tests) is built from
    dry = subprocess.run(
        ["bash", str(ROOT / "sweeps" / "table1_multirun.sh")],
        env={"DRY_RUN": "1", "PATH": "/usr/bin:/bin", "PYTHON": __import__("sys").executable},
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert re.search(rf"\+experiment=\S*{new_row_file}", dry.replace("\\,", ",")), dry
    from depth360.experiments import wandb_sweep

    assert f"- {new_row_file}\n" in wandb_sweep("I")
    cfg = compose_train([f"+experiment={new_row_file}"], tmp_path)
    check_row_config(new_row_file, cfg)
    check_row_runs(new_row_file, tmp_path / "run", sim_cache)
    spec = importlib.util.spec_from_file_location("collect", ROOT / "sweeps" / "collect.py")
    collect = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(collect)
    rows = collect.aggregate(collect.find_runs(tmp_path / "run")[0])
    assert [(r["experiment"], r["row"], r["table"]) for r in rows] == [
        (new_row_file, "-- wo J_sm (test row)", "I")
    ]


@pytest.mark.parametrize(
    ("overrides", "camera", "flip_mode", "lr_scale", "warmup"),
    [
        # The default job: a global lens with its own rate and warm-up (conf/camera_optim/).
        ([], "learned_global", None, 20.0, 100),
        # The paper's camera, one override away: the per-image head, one rate, no warm-up.
        (["camera=paper_head"], "learned", "image", 1.0, 0),
        # Table I reproduces the paper's method, whatever the default camera is.
        (["+experiment=full"], "learned", "image", 1.0, 0),
        (["+experiment=ablation_wo_jlbl"], "learned", "image", 1.0, 0),
        # ... and takes the default camera back with one override.
        (["+experiment=full", "camera=learned_global"], "learned_global", None, 20.0, 100),
        # An experiment's (or the command line's) own optimiser settings win over the camera's.
        (["+experiment=selfsup_learned_camera"], "learned_global", None, 4.0, 1800),
        (["model.optim.camera_lr_scale=3"], "learned_global", None, 3.0, 100),
        # Cameras without a camera_optim file keep the optimiser's defaults.
        (["camera=learned_ucm"], "learned_ucm", None, 1.0, 0),
    ],
)
def test_the_default_camera_and_its_optimiser(overrides, camera, flip_mode, lr_scale, warmup, tmp_path):
    cfg = compose_train(overrides, tmp_path)
    assert cfg.camera.model == camera
    if flip_mode is not None:
        assert cfg.camera.flip_mode == flip_mode
    assert cfg.model.optim.camera_lr_scale == lr_scale
    assert cfg.model.optim.camera_warmup_steps == warmup
    model = hydra.utils.instantiate(cfg.model, _convert_="all")
    optimizer = model.configure_optimizers()
    optimizer = optimizer["optimizer"] if isinstance(optimizer, dict) else optimizer
    groups = {g["name"]: g for g in optimizer.param_groups}
    assert groups["camera"]["lr"] == pytest.approx(cfg.model.optim.lr * lr_scale)
    assert {id(p) for p in groups["camera"]["params"]} == {id(p) for p in model.camera.parameters()}


def test_full_learned_lens_is_the_full_j_at_the_ladder_setting_with_the_floor_camera_gradient_cut(tmp_path):
    """``+experiment=full_learned_lens`` (rung e's recipe) is exactly the command line its results were
    measured with; only the name and the report block differ."""
    recipe = compose_train(["+experiment=full_learned_lens"], tmp_path)
    measured = compose_train(
        [
            "+experiment=full",
            "camera=learned_global",
            "schedule=ladder",
            "test_ckpt=last",
            "loss.fcl_camera_grad=false",
            "loss.lbl_camera_grad=false",
            "trainer.max_steps=4000",
            "model.optim.decay_steps=[3000,4000]",
        ],
        tmp_path,
    )
    assert recipe.camera.model == "learned_global"  # not the paper's per-image head that `full` has
    assert not recipe.loss.fcl_camera_grad and not recipe.loss.lbl_camera_grad and recipe.loss.fcl
    assert recipe.report.table == "ladder" and recipe.report.schedule == "ladder"
    a, b = OmegaConf.to_container(recipe), OmegaConf.to_container(measured)
    for d in (a, b):
        d.pop("task_name"), d.pop("report")
    assert a["model"]["optim"]["decay_steps"] == [3000, "${trainer.max_steps}"]  # ends with the run
    a["model"]["optim"]["decay_steps"] = list(recipe.model.optim.decay_steps)
    assert a == b
    longer = compose_train(["+experiment=full_learned_lens", "trainer.max_steps=6000"], tmp_path)
    assert list(longer.model.optim.decay_steps) == [3000, 6000]
