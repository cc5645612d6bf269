"""Data: readers, projection, the LiDAR simulator, caches and folds (the LightningDataModule
lives in :mod:`mpo_lightning.data.datamodule`)."""

from ..core.errors import DatasetError, ScanError
from .cache import load_cache
from .folds import fold_split
from .ingestion import ingest
from .inputs import panorama as to_panorama  # arrays of points, or a read Scan
from .io import Scan, load_scan, read_panorama, read_scan
from .layout import list_dataset
from .projection import to_grid
from .recordings import read_sequence
from .sensors import HDL32E, SENSORS, Sensor, make_sensor
from .synthetic.build import build_synthetic
from .synthetic.simulator import scans_per_set, simulate_scan

__all__ = [
    "HDL32E", "SENSORS", "DatasetError", "Scan", "ScanError", "Sensor", "build_synthetic",
    "fold_split", "ingest", "list_dataset", "load_cache", "load_scan", "make_sensor", "read_panorama",
    "read_scan", "read_sequence", "scans_per_set", "simulate_scan", "to_grid", "to_panorama",
]
