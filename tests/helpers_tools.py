"""A checkpoint trained in two steps on the tiny data, shared by the tool and notebook tests, and the
in-process composition of the tools' Hydra configs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from helpers import CONF, TINY, run_train
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

#: Data overrides that point a tool's ``data`` group at the tiny built-in set (as TINY does for training).
TINY_DATA = [
    "data.builtin.preset=tiny",
    "data.lens_size=[64,64]",
    "data.num_workers=0",
    "data.batch_size_real=2",
    "data.batch_size_sim=2",
    "data.eval_batch_size=4",
]


@dataclass(frozen=True)
class Trained:
    ckpt: Path
    run_dir: Path
    results: dict[str, float]  # the training run's final metrics, test/... included


_TRAINED: dict[str, Trained] = {}


def trained_checkpoint(tmp_path_factory, sim_cache: Path) -> Trained:
    """Train once per test session (two steps, then the run's own test of the final weights)."""
    key = str(tmp_path_factory.getbasetemp())
    if key not in _TRAINED:
        out = tmp_path_factory.mktemp("tools_train")
        results = run_train([*TINY, "trainer.max_steps=2", "trainer.num_sanity_val_steps=0"], out, sim_cache)
        ckpt = out / "checkpoints" / "last.ckpt"
        assert ckpt.is_file(), sorted(p.name for p in out.rglob("*"))
        _TRAINED[key] = Trained(ckpt, out, results)
    return _TRAINED[key]


def compose_tool(name: str, overrides: list[str]) -> DictConfig:
    """``conf/<name>.yaml`` composed with overrides, as the ``python -m depth360.<name>`` command would."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(name, overrides=overrides)
