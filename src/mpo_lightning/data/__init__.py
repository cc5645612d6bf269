"""Data: readers, projection, the LiDAR simulator, caches and folds (no torch imports here;
the LightningDataModule lives in :mod:`mpo_lightning.data.datamodule`)."""

from ..core.errors import DatasetError, ScanError
from .cache import build_synthetic, ingest, list_dataset, load_cache
from .folds import fold_split
from .io import load_scan, read_panorama, read_scan
from .projection import HDL32E, Sensor, to_panorama
from .synthetic.simulator import scans_per_set, simulate_scan

__all__ = [
    "HDL32E", "DatasetError", "ScanError", "Sensor", "build_synthetic", "fold_split", "ingest",
    "list_dataset", "load_cache", "load_scan", "read_panorama", "read_scan", "scans_per_set",
    "simulate_scan", "to_panorama",
]
