"""DDP is correct, not only configured: two CPU processes (gloo) train, validate and test.

``python train.py trainer=ddp trainer.accelerator=cpu trainer.devices=2`` (Lightning's subprocess
launcher re-runs train.py for rank 1) on the tiny data with an odd number of test images, so that a
sampler padding the processes' shares with repeats would show. The test metrics must aggregate over
both processes: each process's DepthMetrics saw a part of the test images, their counts add up to the
test set, and the DDP metrics equal a single-process test of the same checkpoint.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import hydra
import lightning as L
import torch
from helpers import TINY, compose_train

ROOT = Path(__file__).resolve().parents[1]
#: Odd, so that two processes cannot split it evenly.
N_EVAL = 3


class CountProbe(L.Callback):
    """Per process: how many test images its metrics saw, and the sum over the processes.

    A callback's ``on_test_epoch_end`` runs before the module's, which computes and resets them.
    """

    def __init__(self, out: str) -> None:
        self.out = Path(out)

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        names = list(pl_module.test_metrics)
        counts = [float(pl_module.test_metrics[n]["main__raw"].count) for n in names]
        local = torch.tensor(counts, dtype=torch.float64)
        total = local.clone()
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            torch.distributed.all_reduce(total)
        self.out.mkdir(parents=True, exist_ok=True)
        record = {
            "rank": trainer.global_rank,
            "world_size": trainer.world_size,
            "local": dict(zip(names, local.tolist())),
            "total": dict(zip(names, total.tolist())),
        }
        (self.out / f"rank{trainer.global_rank}.json").write_text(json.dumps(record))


def test_ddp_two_cpu_processes_aggregate_the_test_metrics(sim_cache, tmp_path):
    common = [
        *TINY,
        "trainer.max_steps=2",
        "trainer.val_check_interval=2",
        "trainer.num_sanity_val_steps=0",
        f"data.max_eval_samples={N_EVAL}",
        "test_ckpt=last",
    ]
    run_dir, probe = tmp_path / "ddp", tmp_path / "probe"
    path = [str(ROOT / "src"), str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")]
    env = {
        **os.environ,
        "DEPTH360_CACHE": str(sim_cache),
        "WANDB_MODE": "offline",
        # The repository's code and this file (for CountProbe) in the launched processes.
        "PYTHONPATH": os.pathsep.join(path),
    }
    cmd = [
        sys.executable,
        "train.py",
        "trainer=ddp",
        "trainer.accelerator=cpu",
        "trainer.devices=2",
        *common,
        f"hydra.run.dir={run_dir}",
        "+callbacks.probe._target_=test_ddp.CountProbe",
        f"+callbacks.probe.out={probe}",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]

    # Both processes tested a disjoint share; together exactly the test set, no repeats.
    ranks = [json.loads((probe / f"rank{r}.json").read_text()) for r in (0, 1)]
    assert [r["world_size"] for r in ranks] == [2, 2]
    for name in ("sim", "real"):
        local = [r["local"][name] for r in ranks]
        assert all(0 < c < N_EVAL for c in local), (name, local)
        assert sum(local) == N_EVAL and ranks[0]["total"][name] == N_EVAL

    # One results.json (rank 0), holding the aggregated test metrics.
    ddp = json.loads((run_dir / "results.json").read_text())["metrics"]

    # The same checkpoint tested in one process.
    cfg = compose_train([*common, "trainer.accelerator=cpu"], tmp_path / "single", sim_cache)
    datamodule = hydra.utils.instantiate(cfg.data, _convert_="all")
    from depth360.module import Depth360Module

    model = Depth360Module.load_from_checkpoint(run_dir / "checkpoints" / "last.ckpt", map_location="cpu")
    trainer = L.Trainer(
        accelerator="cpu", devices=1, logger=False, enable_checkpointing=False, enable_progress_bar=False
    )
    trainer.test(model, datamodule=datamodule, verbose=False)
    single = model.test_results
    keys = [k for k in single if k.startswith(("test/sim/", "test/real/"))]
    assert "test/sim/abs_rel" in keys and "test/real/abs_rel_ms" in keys
    for key in keys:
        assert math.isclose(ddp[key], single[key], rel_tol=1e-4, abs_tol=1e-6), (key, ddp[key], single[key])
