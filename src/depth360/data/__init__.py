"""Datasets and data modules (layouts: docs/data_layout.md, real datasets: docs/datasets.md).

The names below load on first use: the simulator writes its files through ``depth360.data.io`` and its
processes (the CLI, each rendering worker) should not import Lightning, which the data modules need.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_EXPORTS = {
    "CityscapesDataModule": "cityscapes",
    "DataError": "io",
    "Depth360DataModule": "datamodule",
    "FolderDataModule": "folder",
    "GSSequenceDataset": "gs",
    "KittiDataModule": "kitti",
    "KittiOdometryDataModule": "odometry",
    "MixedDataModule": "mixed",
    "SimPairsDataset": "simpairs",
}

__all__ = [
    "CityscapesDataModule",
    "DataError",
    "Depth360DataModule",
    "FolderDataModule",
    "GSSequenceDataset",
    "KittiDataModule",
    "KittiOdometryDataModule",
    "MixedDataModule",
    "SimPairsDataset",
]

if TYPE_CHECKING:
    from depth360.data.cityscapes import CityscapesDataModule
    from depth360.data.datamodule import Depth360DataModule
    from depth360.data.folder import FolderDataModule
    from depth360.data.gs import GSSequenceDataset
    from depth360.data.io import DataError
    from depth360.data.kitti import KittiDataModule
    from depth360.data.mixed import MixedDataModule
    from depth360.data.odometry import KittiOdometryDataModule
    from depth360.data.simpairs import SimPairsDataset


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
