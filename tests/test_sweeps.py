"""Sweeps over Table I: the Hydra multirun script, results.json, sweeps/collect.py, W&B and SLURM configs."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import statistics
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from helpers import CONF, TINY, compose_train
from test_experiments import ROWS

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "sweeps"


def _load_collect():
    spec = importlib.util.spec_from_file_location("sweeps_collect", SWEEPS / "collect.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


collect = _load_collect()


# ---------------------------------------------------------------------------------------- configs
def test_wandb_sweep_names_existing_experiments(tmp_path):
    from depth360.experiments import wandb_sweep

    text = (SWEEPS / "table1.yaml").read_text()
    assert text == wandb_sweep("I"), (
        "regenerate: python -m depth360.experiments wandb-sweep I > sweeps/table1.yaml"
    )
    sweep = yaml.safe_load(text)
    assert sweep["program"] == "train.py" and (ROOT / sweep["program"]).is_file()
    assert sweep["method"] == "grid"
    assert "${args_no_hyphens}" in sweep["command"]
    params = sweep["parameters"]
    assert set(params) == {"+experiment", "seed"}
    experiments = params["+experiment"]["values"]
    assert experiments == ROWS
    for name in experiments:
        assert (CONF / "experiment" / f"{name}.yaml").is_file(), name
    seeds = params["seed"]["values"]
    assert len(seeds) >= 2 and all(isinstance(s, int) for s in seeds)
    # What an agent runs composes: ${args_no_hyphens} plus the command's own overrides.
    extra = [c for c in sweep["command"] if not c.startswith("${")]
    for name in experiments:
        cfg = compose_train([f"+experiment={name}", f"seed={seeds[-1]}", *extra], tmp_path)
        assert cfg.task_name == name and cfg.seed == seeds[-1] and cfg.logger.wandb.offline is False


@pytest.mark.parametrize("schedule", ["cpu", "paper"])
def test_multirun_script_covers_the_table(schedule, tmp_path):
    assert os.access(SWEEPS / "table1_multirun.sh", os.X_OK)
    env = {"DRY_RUN": "1", "PATH": os.environ["PATH"], "PYTHON": sys.executable, "SCHEDULE": schedule}
    out = subprocess.run(
        ["bash", str(SWEEPS / "table1_multirun.sh"), "trainer=cpu"], env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    args = out.stdout.replace("\\,", ",").replace("\\$", "$").replace("\\{", "{").replace("\\}", "}").split()
    (experiments,) = [a.split("=", 1)[1] for a in args if a.startswith("+experiment=")]
    assert experiments.split(",") == ROWS
    assert f"schedule={schedule}" in args and "trainer=cpu" in args and "-m" in args
    sweep_dir = next(a for a in args if a.startswith("hydra.sweep.dir="))
    assert ("table1_paper/" in sweep_dir) is (schedule == "paper")


def test_slurm_launcher_follows_the_trainer():
    launcher = yaml.safe_load((CONF / "hydra" / "launcher" / "slurm.yaml").read_text())
    assert "submitit_slurm" in launcher["defaults"]
    assert launcher["nodes"] == "${trainer.num_nodes}" and launcher["tasks_per_node"] == "${trainer.devices}"
    ddp = yaml.safe_load((CONF / "trainer" / "ddp.yaml").read_text())
    assert ddp["strategy"] == "ddp" and {"devices", "num_nodes"} <= set(ddp)


def test_slurm_launcher_composes():
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher", reason="pip install -e '.[slurm]'")
    from hydra import compose, initialize_config_dir

    overrides = ["hydra/launcher=slurm", "+experiment=full", "trainer=ddp", "trainer.devices=4"]
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(
            "train",
            overrides=[*overrides, "trainer.num_nodes=2", "hydra.sweep.dir=/sweep"],
            return_hydra_config=True,
        )
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher")
    assert (launcher.nodes, launcher.tasks_per_node, launcher.gpus_per_node) == (2, 4, 4)
    assert launcher.name == "full" and launcher.submitit_folder.startswith("/sweep/")


# ---------------------------------------------------------------------------------------- collect
def _fake_run(root: Path, job: str, experiment: str, seed: int, abs_rel: float, ms: bool, order=None) -> None:
    run = root / job
    (run / ".hydra").mkdir(parents=True)
    record = {
        "task_name": experiment,
        "experiment": experiment,
        "seed": seed,
        "report": {"row": f"row {experiment}", "median_scaled": ms, "eval_set": "sim", "order": order},
        "table_metrics": {"abs_rel": abs_rel, "a1": 0.5},
        "view_metrics": {
            "oracle": {"abs_rel": 0.0, "a1": 1.0},
            "constant": {"abs_rel": 0.6 if ms else 0.8, "a1": 0.3},
            "z80": {"abs_rel": 2 * abs_rel},
        },
        "wall_s": 100.0 + seed,
        "metrics": {},
    }
    (run / "results.json").write_text(json.dumps(record))


def test_collect_mean_std_order_and_missing_runs(tmp_path):
    root = tmp_path / "multirun"
    values = [0.2, 0.3, 0.4]
    for seed, v in enumerate(values):
        _fake_run(root, f"{seed}_b_seed{seed}", "b", seed, v, ms=False, order=5)
    _fake_run(root, "3_a_seed0", "a", 0, 0.9, ms=True, order=1)
    (root / "4_c_seed0" / ".hydra").mkdir(parents=True)  # a job that died before writing results
    paths = collect.collect(root, tmp_path / "out")
    rows = list(csv.DictReader(paths["csv"].open()))
    assert [r["experiment"] for r in rows] == ["a", "b"]  # table order, not name or time
    a, b = rows
    assert a["eval"] == "median-scaled" and b["eval"] == "raw"
    assert b["n"] == "3" and b["seeds"] == "0 1 2"
    assert float(b["abs_rel_mean"]) == pytest.approx(statistics.fmean(values))
    assert float(b["abs_rel_std"]) == pytest.approx(statistics.stdev(values))
    assert math.isnan(float(a["abs_rel_std"]))  # one seed: no spread
    assert float(b["wall_s_mean"]) == pytest.approx(101.0)
    md = paths["md"].read_text()
    assert "| row b | `b` | raw (sim) | 0.300 ± 0.100 |" in md
    assert "| row a | `a` | median-scaled (sim) | 0.900 |" in md
    assert "4_c_seed0" in md and "Missing results (1 runs" in md
    # Reference rows per (set, mode), and the secondary Z column beside the headline.
    oracle = "| *oracle (GT through the model's clamps, true lens)* | *oracle* |"
    assert f"{oracle} median-scaled (sim) | 0.000 |" in md and f"{oracle} raw (sim) | 0.000 ± 0.000 |" in md
    assert "| *constant (median GT)* | *constant* | raw (sim) | 0.800 ± 0.000 |" in md  # 3 runs
    assert "| *constant (median GT)* | *constant* | median-scaled (sim) | 0.600 |" in md
    b_line = next(line for line in md.splitlines() if line.startswith("| row b "))
    assert "| 0.600 ± 0.200 |" in b_line  # z80 Abs-Rel, mean ± std over the seeds
    assert len(list(csv.DictReader(paths["runs"].open()))) == 4


def test_collect_variants_and_the_learned_lens_columns(tmp_path):
    """Variants of one experiment (``report.variant``) are rows of their own; a learned lens adds the
    worst lens's camera errors, mean ± std over seeds."""
    root = tmp_path / "lens"
    for variant, errs in (("global", (0.4, 0.6)), ("ucm", (1.5, 2.5))):
        for seed, err in enumerate(errs):
            _fake_run(root, f"{variant}{seed}", "d", seed, 0.2, ms=False)
            path = root / f"{variant}{seed}" / "results.json"
            rec = json.loads(path.read_text())
            rec["report"]["variant"] = variant
            rec["metrics"] = {
                "test/sim/camera/front/ray_err_median_deg": err,
                "test/sim/camera/back/ray_err_median_deg": err / 2,  # the front lens is the worse
                "test/sim/camera/front/ray_err_max_deg": 3 * err,
                "test/sim/camera/back/ray_err_max_deg": 1.0,
                "test/sim/camera/front/principal_point_err": 0.01,
                "test/sim/camera/back/principal_point_err": 0.002,
                "test/real/camera/front/ray_err_median_deg": 99.0,  # another set: not this row's
            }
            path.write_text(json.dumps(rec))
    _fake_run(root, "known", "b", 0, 0.2, ms=False)
    paths = collect.collect(root, tmp_path / "out")
    rows = {r["experiment"]: r for r in csv.DictReader(paths["csv"].open())}
    assert set(rows) == {"b", "d[global]", "d[ucm]"}
    assert float(rows["d[global]"]["ray_err_median_deg_mean"]) == pytest.approx(0.5)
    assert float(rows["d[ucm]"]["ray_err_median_deg_std"]) == pytest.approx(statistics.stdev([1.5, 2.5]))
    assert float(rows["d[ucm]"]["ray_err_max_deg_mean"]) == pytest.approx(6.0)
    assert float(rows["d[global]"]["principal_point_err_mean"]) == pytest.approx(1.0)  # percent
    assert math.isnan(float(rows["b"]["ray_err_median_deg_mean"]))
    md = paths["md"].read_text()
    assert "lens err median °" in md.splitlines()[0]
    line = next(x for x in md.splitlines() if "`d[global]`" in x)
    assert "| 0.500 ± 0.141 | 1.500 ± 0.424 | 1.000 ± 0.000 |" in line


def test_collect_rejects_mixed_evaluation_modes(tmp_path):
    _fake_run(tmp_path, "0", "x", 0, 0.2, ms=False)
    _fake_run(tmp_path, "1", "x", 1, 0.2, ms=True)
    with pytest.raises(ValueError, match="evaluation mode"):
        collect.collect(tmp_path, tmp_path / "out")


# ---------------------------------------------------------------------------------------- end to end
def test_table1_multirun_then_collect(sim_cache, tmp_path):
    """Two rows (one raw, one median scaled) x two seeds through the real CLI multirun, then the table."""
    rows, seeds = ["monodepth2_half_sphere", "alhashim"], [0, 1]
    sweep_dir = tmp_path / "sweep"
    env = {
        **os.environ,
        "DEPTH360_CACHE": str(sim_cache),
        "WANDB_MODE": "offline",
        "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
        "PYTHON": sys.executable,
        "ROWS": " ".join(rows),
        "SEEDS": ",".join(map(str, seeds)),
        "SWEEP_DIR": str(sweep_dir),
    }
    tiny = [o for o in TINY if not o.startswith("logger=")] + [
        "logger=default",  # W&B (offline) + CSV: the jobs share a process, each must get its own W&B run
        "trainer.max_steps=2",
        "trainer.num_sanity_val_steps=0",
        "data.max_eval_samples=2",
    ]
    proc = subprocess.run(
        ["bash", str(SWEEPS / "table1_multirun.sh"), *tiny],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]

    # One folder per (row, seed), each with its results.json.
    runs = {}
    for path in sorted(sweep_dir.glob("*/results.json")):
        rec = json.loads(path.read_text())
        assert path.parent.name.endswith(f"_{rec['experiment']}_seed{rec['seed']}")
        assert len(list((path.parent / "wandb").glob("offline-run-*"))) == 1, path.parent
        runs[(rec["experiment"], rec["seed"])] = rec
    assert set(runs) == {(r, s) for r in rows for s in seeds}

    # The table: Table I's order and labels, each row in its own evaluation mode, mean ± std over seeds.
    table = {r["experiment"]: r for r in csv.DictReader((sweep_dir / "table1.csv").open())}
    assert list(table) == rows
    assert table["monodepth2_half_sphere"]["row"] == "monodepth2 ‡ †"
    assert table["alhashim"]["row"] == "Alhashim et al."
    for name, key in (("monodepth2_half_sphere", "test/sim/abs_rel_ms"), ("alhashim", "test/sim/abs_rel")):
        row = table[name]
        assert row["eval"] == ("median-scaled" if key.endswith("_ms") else "raw")
        assert row["n"] == "2" and row["seeds"] == "0 1"
        values = [runs[(name, s)]["metrics"][key] for s in seeds]
        assert values[0] != values[1]  # the seed is a real axis
        assert float(row["abs_rel_mean"]) == pytest.approx(statistics.fmean(values))
        assert float(row["abs_rel_std"]) == pytest.approx(statistics.stdev(values))
        assert float(row["wall_s_mean"]) > 0
    md = (sweep_dir / "table1.md").read_text()
    assert "monodepth2 ‡ †" in md and "Alhashim et al." in md and "(n=2)" in md and " ± " in md
    assert "Missing results" not in md
    assert md.splitlines()[0] in proc.stdout  # the script prints the table
