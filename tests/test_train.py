"""`train.py` end to end: the CLI, fast_dev_run, and that training really learns."""

import math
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
    """120 steps on the tiny set: J falls clearly below its start, every term trains, and the
    test tables carry finite metrics with the oracle at zero.

    The tiny set (a handful of simulator pairs) cannot show generalisation to its test scene: since the
    network starts at a plausible depth (``model.init_depth``), the untrained network already scores
    about what the trained one does there (measured: sim Abs-Rel 0.547 untrained, 0.566 after 240
    steps; J itself is as low after 120 steps as after 240: 0.368 and 0.428 over the last 5 logs).
    Depth learning on held-out scenes is measured by the ladder (docs/ladder.md)."""
    common = [
        *TINY,
        "test_ckpt=last",
        "trainer.val_check_interval=1.0",
        "trainer.check_val_every_n_epoch=5",  # epochs are 8 steps: 3 validations, not 15
    ]
    after = run_train(
        [*common, "trainer.max_steps=120", "trainer.log_every_n_steps=5"], tmp_path / "trained", sim_cache
    )
    for name in ("sim", "real"):
        assert math.isfinite(after[f"test/{name}/abs_rel"]) and after[f"test/{name}/oracle/abs_rel"] <= 0.01
    import csv

    rows = list(csv.DictReader(open(next((tmp_path / "trained").rglob("metrics.csv")))))
    j = [float(r["train/J"]) for r in rows if r.get("train/J")]
    assert len(j) > 20
    first, last = sum(j[:5]) / 5, sum(j[-5:]) / 5
    assert last < 0.9 * first  # measured 0.529 -> 0.368 (the start is already at a plausible depth)
    for term in ("J_bimg", "J_depth", "J_fcl", "J_lbl", "J_pose", "J_sm"):
        assert any(r.get(f"train/{term}") for r in rows), term
