"""Run ``train.py``'s job in-process from a list of Hydra overrides (fast: one interpreter)."""

from __future__ import annotations

from pathlib import Path

from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, open_dict

from depth360 import CONF_DIR

CONF = CONF_DIR

#: Overrides that make any experiment tiny: the tiny simulator preset at the smallest lens size the
#: networks take, no worker processes, CSV logging only.
TINY = [
    "data.builtin.preset=tiny",
    "data.lens_size=[64,64]",
    "data.num_workers=0",
    "data.batch_size_real=2",
    "data.batch_size_sim=2",
    "data.eval_batch_size=4",
    "logger=csv",
    "trainer.enable_progress_bar=false",
]


#: The tiny preset with the clean domain's sequences written, as ``ensure_builtin`` overrides (the
#: ladder tests pass the same as ``+data.builtin...`` Hydra overrides).
TINY_SEQUENCE_OVERRIDES = {
    "domains": {"sim": {"write_sequences": True, "frames": 40, "stride": 1, "reflection": 0.0}},
    "kitti": {"enabled": False},
}


def compose_train(overrides: list[str], out: Path, cache: Path | None = None) -> DictConfig:
    """The composed training config with run and cache folders pointed at ``out`` / ``cache``."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("train", overrides=[*overrides, f"paths.output_dir={out}"])
    with open_dict(cfg):
        cfg.paths.cache_dir = str(cache or out / "cache")
    return cfg


def run_train(overrides: list[str], out: Path, cache: Path | None = None) -> dict[str, float]:
    """Compose and run; returns the final metrics (fit callback metrics + test results)."""
    from depth360.train import run_and_collect

    return run_and_collect(compose_train(overrides, out, cache))


def clean_sim_sequences(cache_dir: Path, size: int, frames: int):
    """Clean ``sim``-domain sequences of the tiny preset (no view-dependent floor mirror, no KITTI).

    Returns the train-mode dataset (A and its sources), ``sample(i)`` - item ``i`` drawn with seed ``i``,
    with the GT Z-depth of its target frame added as ``depth`` - and the sequence's ``camera.json``.
    """
    import json

    import torch

    from depth360.data import GSSequenceDataset
    from depth360.sim import ensure_builtin

    paths = ensure_builtin(
        "tiny",
        cache_dir=cache_dir,
        progress=False,
        workers=1,
        image={"lens_size": size},
        domains={"sim": {"write_sequences": True, "frames": frames, "stride": 1, "reflection": 0.0}},
        kitti={"enabled": False},
    )
    root = paths.gs_sim_root
    train = GSSequenceDataset(root, "train", (size, size), mode="train", n_g=5, m_r=1)
    evals = GSSequenceDataset(root, "train", (size, size), mode="eval")

    def sample(i: int) -> dict:
        torch.manual_seed(i)
        item = train[i]
        item["depth"] = evals[evals.index.index(train.index[i])]["depth"]
        return item

    camera = json.loads((root / train.sequences[0].name / "camera.json").read_text())
    return train, sample, camera
