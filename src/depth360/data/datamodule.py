"""The Lightning data module of the spherical-camera experiments (GS sequences + simulator pairs).

Training batches are a dict ``{"real": ..., "sim": ...}`` (Lightning's CombinedLoader,
``max_size_cycle``): the paper's mix of real sequence samples (self-supervised terms) and simulator
pairs (J_depth), 12 + 12 per step in the paper, fewer in the CPU default. ``train_sources`` leaves
one out for the rows that do not use it (monodepth2: real only; Alhashim et al.: sim only).

Validation runs on the simulator's validation environments (GT depth that training may use).
Testing runs on the test split of each configured domain: the simulator pairs (``sim``) and the GS
sequences' evaluation-only depth (``real``) when present.

With ``builtin`` set, the data are the built-in simulator's: ``prepare_data`` (rank 0) generates the
preset into the cache if missing; ``setup`` only reads it.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

import lightning as L
from torch.utils.data import DataLoader, Dataset

from depth360.contracts import EvalSet, EvalSetsMixin
from depth360.data.distributed import eval_sampler
from depth360.data.gs import GSSequenceDataset
from depth360.data.io import DataError, report_skipped
from depth360.data.resumable import ResumableTrainData
from depth360.data.simpairs import SimPairsDataset

log = logging.getLogger(__name__)


class Depth360DataModule(EvalSetsMixin, ResumableTrainData, L.LightningDataModule):
    """GS-style sequences (``real``) and simulator pairs (``sim``).

    Args:
        real_root: GS-style dataset folder (or None).
        sim_root: simulator-pairs folder (or None).
        builtin: ``{"preset": ..., "cache_dir": ...}`` to use (and generate) the built-in data for
            whichever root is None.
        lens_size: ``(h, w)`` per lens fed to the networks.
        batch_size_real, batch_size_sim: training samples per step of each kind.
        eval_batch_size: validation/test batch size.
        train_sources: which kinds feed training (``real``, ``sim``).
        n_g, m_r: source window and footprint steps (paper: 5, 5).
        source_frames: ``random`` (the paper: one source within +-n_g) or ``both`` (one before and one
            after the target, monodepth2's -1/+1 within +-n_g).
        flip_prob: horizontal-flip augmentation probability.
        on_error: ``raise`` or ``skip`` bad samples (skips are counted and reported).
        num_workers: DataLoader workers.
        max_eval_samples: evaluate on at most this many evenly spaced samples of each set.
        builtin_sequences: which built-in domain supplies the GS-style sequences: ``real`` (sensor
            effects, reflective floor) or ``sim`` (clean shading; the preset must write them,
            ``domains.sim.write_sequences``, as the ``ladder`` preset does).
    """

    def __init__(
        self,
        real_root: str | None = None,
        sim_root: str | None = None,
        builtin: dict | None = None,
        lens_size: Sequence[int] = (128, 128),
        batch_size_real: int = 12,
        batch_size_sim: int = 12,
        eval_batch_size: int = 8,
        train_sources: Sequence[str] = ("real", "sim"),
        n_g: int = 5,
        m_r: int = 5,
        flip_prob: float = 0.5,
        on_error: str = "raise",
        num_workers: int = 2,
        max_eval_samples: int | None = None,
        builtin_sequences: str = "real",
        source_frames: str = "random",
    ) -> None:
        super().__init__()
        unknown = set(train_sources) - {"real", "sim"}
        if unknown or not train_sources:
            raise ValueError(
                f"train_sources: expected a non-empty subset of ['real', 'sim'], got {list(train_sources)}"
            )
        self.real_root = real_root
        self.sim_root = sim_root
        self.builtin = dict(builtin) if builtin else None
        self.lens_size = (int(lens_size[0]), int(lens_size[1]))
        self.batch_size_real, self.batch_size_sim = batch_size_real, batch_size_sim
        self.eval_batch_size = eval_batch_size
        self.train_sources = tuple(train_sources)
        self.n_g, self.m_r, self.flip_prob = n_g, m_r, flip_prob
        self.source_frames = source_frames
        self.on_error, self.num_workers = on_error, num_workers
        self.max_eval_samples = max_eval_samples
        if builtin_sequences not in ("real", "sim"):
            raise ValueError(f"data.builtin_sequences: expected 'real' or 'sim', got {builtin_sequences!r}")
        self.builtin_sequences = builtin_sequences
        self.train_sets: dict[str, Dataset] = {}
        self.val_sets: list[EvalSet] = []
        self.test_sets: list[EvalSet] = []
        if self.real_root is None and self.sim_root is None and self.builtin is None:
            raise ValueError(
                "data: set real_root and/or sim_root, or builtin to use the built-in simulator data"
            )

    # ------------------------------------------------------------------ roots
    def _builtin_paths(self):
        # Generates the preset if missing; prepare_data runs it on rank 0 before any setup, so by
        # the time other ranks call it the data are complete and it only checks the marker.
        from depth360.sim import ensure_builtin

        cfg = dict(self.builtin or {})
        preset = cfg.pop("preset", "default")
        return ensure_builtin(preset, **cfg)

    def prepare_data(self) -> None:
        if self.builtin is not None and (self.real_root is None or self.sim_root is None):
            self._builtin_paths()

    def roots(self) -> tuple[Path | None, Path | None]:
        real, sim = self.real_root, self.sim_root
        if self.builtin is not None and (real is None or sim is None):
            paths = self._builtin_paths()
            if real is None and self.builtin_sequences == "sim":
                if paths.gs_sim_root is None:
                    raise DataError(
                        f"data.builtin_sequences=sim: the built-in preset {self.builtin.get('preset')!r} "
                        "writes no sim-domain sequences; use data.builtin.preset=ladder (or a preset with "
                        "domains.sim.write_sequences=true)"
                    )
                real = paths.gs_sim_root
            real = real or paths.gs_root
            sim = sim or paths.pairs_root
        return (Path(real) if real else None), (Path(sim) if sim else None)

    # ------------------------------------------------------------------ datasets
    def setup(self, stage: str | None = None) -> None:
        real, sim = self.roots()
        common = {"lens_size": self.lens_size, "on_error": self.on_error}
        if stage in (None, "fit"):
            self.train_sets = {}
            if "real" in self.train_sources:
                if real is None:
                    raise DataError("data: train_sources includes 'real' but no GS-style root is configured")
                self.train_sets["real"] = GSSequenceDataset(
                    real,
                    "train",
                    mode="train",
                    n_g=self.n_g,
                    m_r=self.m_r,
                    flip_prob=self.flip_prob,
                    source_frames=self.source_frames,
                    **common,
                )
            if "sim" in self.train_sources:
                if sim is None:
                    raise DataError(
                        "data: train_sources includes 'sim' but no simulator-pairs root is configured"
                    )
                self.train_sets["sim"] = SimPairsDataset(sim, "train", flip_prob=self.flip_prob, **common)
        if stage in (None, "fit", "validate"):
            self.val_sets = (
                [_depth_set("sim", SimPairsDataset(sim, "val", **common))] if sim is not None else []
            )
        if stage in (None, "test"):
            self.test_sets = []
            if sim is not None:
                self.test_sets.append(_depth_set("sim", SimPairsDataset(sim, "test", **common)))
            if real is not None and _has_eval_depth(real):
                self.test_sets.append(
                    _depth_set("real", GSSequenceDataset(real, "test", mode="eval", **common))
                )
        report_skipped(self.skipped(), f"data (stage {getattr(stage, 'value', stage) or 'all'})")

    def dataset_rig(self):
        """``(where, CameraRig)`` of the GS-style data (``dataset.yaml``'s ``rig``), or None."""
        sets = list(self.train_sets.values()) + [s.dataset for s in self.val_sets + self.test_sets]
        for d in sets:
            if isinstance(d, GSSequenceDataset):
                return f"{d.root / 'dataset.yaml'}", d.rig
        return None

    def set_rig(self, rig) -> None:
        """Use ``rig`` for the velocity poses of every GS-style set (``rig_mismatch=warn``)."""
        sets = list(self.train_sets.values()) + [s.dataset for s in self.val_sets + self.test_sets]
        for d in sets:
            if isinstance(d, GSSequenceDataset):
                d.rig = rig

    def skipped(self) -> list[str]:
        """Bad frames dropped at setup (``on_error=skip``)."""
        sets = list(self.train_sets.values()) + [s.dataset for s in self.val_sets + self.test_sets]
        return [s for d in sets for s in getattr(d, "skipped", [])]

    # ------------------------------------------------------------------ loaders
    def _loader(self, dataset: Dataset, batch_size: int, shuffle: bool) -> DataLoader:
        return DataLoader(
            dataset,
            batch_size=batch_size,
            shuffle=shuffle,
            sampler=None if shuffle else eval_sampler(dataset),
            num_workers=self.num_workers,
            drop_last=shuffle,
            persistent_workers=self.num_workers > 0,
            pin_memory=False,
        )

    def _eval_subset(self, dataset: Dataset) -> Dataset:
        if self.max_eval_samples is None or len(dataset) <= self.max_eval_samples:
            return dataset
        from torch.utils.data import Subset

        step = len(dataset) / self.max_eval_samples
        return Subset(dataset, [int(i * step) for i in range(self.max_eval_samples)])

    def train_dataloader(self) -> DataLoader:
        """One resumable loader of ``{"real": batch, "sim": batch}`` (depth360.data.resumable)."""
        sizes = {"real": self.batch_size_real, "sim": self.batch_size_sim}
        where = {k: f"{getattr(d, 'root', k)} (split 'train')" for k, d in self.train_sets.items()}
        return self.resumable_loader(self.train_sets, sizes, where, self.num_workers)

    def val_dataloader(self) -> list[DataLoader]:
        return [
            self._loader(self._eval_subset(d.dataset), self.eval_batch_size, False) for d in self.val_sets
        ]

    def test_dataloader(self) -> list[DataLoader]:
        return [
            self._loader(self._eval_subset(d.dataset), self.eval_batch_size, False) for d in self.test_sets
        ]


def _depth_set(name: str, dataset: Dataset) -> EvalSet:
    """A depth evaluation set with its dataset's true camera (``camera.json``), where known."""
    return EvalSet(name, dataset, "depth", getattr(dataset, "camera", None))


def _has_eval_depth(root: Path) -> bool:
    try:
        from depth360.data.io import read_split

        names = read_split(root, "test")
    except DataError:
        return False
    return all((root / n / "depth").is_dir() for n in names)
