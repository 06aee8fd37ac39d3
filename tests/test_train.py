"""`train.py` end to end: the CLI, fast_dev_run, and that training really learns."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import TINY, run_train

ROOT = Path(__file__).resolve().parents[1]


def test_train_py_fast_dev_run_cli(sim_cache, tmp_path):
    """The literal command line, as a user runs it (one subprocess; the rest run in-process)."""
    env = {**os.environ, "DEPTH360_CACHE": str(sim_cache), "WANDB_MODE": "offline"}
    cmd = [sys.executable, "train.py", "trainer.fast_dev_run=true", *TINY, f"hydra.run.dir={tmp_path}"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "Depth360 test results" in proc.stdout
    assert "| sim |" in proc.stdout and "| real |" in proc.stdout


def test_unknown_override_is_an_error(sim_cache, tmp_path):
    env = {**os.environ, "DEPTH360_CACHE": str(sim_cache)}
    cmd = [sys.executable, "train.py", "loss.lambda_flor=0.2", f"hydra.run.dir={tmp_path}"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "lambda_flor" in proc.stderr


@pytest.mark.slow
def test_training_learns(sim_cache, tmp_path):
    """A few hundred steps on the tiny set: J falls and test Abs-Rel beats the untrained network."""
    common = [
        *TINY,
        "test_ckpt=last",
        "trainer.val_check_interval=1.0",
        "trainer.check_val_every_n_epoch=1",
    ]
    before = run_train([*common, "trainer.max_steps=1", "model.optim.lr=1e-12"], tmp_path / "init", sim_cache)
    after = run_train(
        [*common, "trainer.max_steps=240", "trainer.log_every_n_steps=5"], tmp_path / "trained", sim_cache
    )
    assert after["test/sim/abs_rel"] < 0.6 * before["test/sim/abs_rel"]
    assert after["test/real/abs_rel"] < 0.8 * before["test/real/abs_rel"]
    import csv

    rows = list(csv.DictReader(open(next((tmp_path / "trained").rglob("metrics.csv")))))
    j = [float(r["train/J"]) for r in rows if r.get("train/J")]
    assert len(j) > 20
    first, last = sum(j[:5]) / 5, sum(j[-5:]) / 5
    assert last < 0.7 * first
