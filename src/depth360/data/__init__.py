"""Datasets and data modules (layouts: docs/data_layout.md)."""

from depth360.data.datamodule import Depth360DataModule
from depth360.data.gs import GSSequenceDataset
from depth360.data.io import DataError
from depth360.data.simpairs import SimPairsDataset

__all__ = ["DataError", "Depth360DataModule", "GSSequenceDataset", "SimPairsDataset"]
