"""Datasets and data modules (layouts: docs/data_layout.md, real datasets: docs/datasets.md)."""

from depth360.data.cityscapes import CityscapesDataModule
from depth360.data.datamodule import Depth360DataModule
from depth360.data.folder import FolderDataModule
from depth360.data.gs import GSSequenceDataset
from depth360.data.io import DataError
from depth360.data.kitti import KittiDataModule
from depth360.data.mixed import MixedDataModule
from depth360.data.odometry import KittiOdometryDataModule
from depth360.data.simpairs import SimPairsDataset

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
