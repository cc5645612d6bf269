"""Files as model inputs: a scan or panorama file read and projected exactly as training data
is, and the files a ``predict`` input names (a file, a folder, a glob)."""

from __future__ import annotations

import glob
import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from ..core.errors import ConfigError, ScanError
from .io import PANORAMA_SUFFIXES, SCAN_SUFFIXES, load_scan, read_panorama
from .projection import Sensor, to_panorama

CHANNELS = {"depth": [0], "reflectance": [1], "both": [0, 1]}
log = logging.getLogger(__name__)
_TOLD: set = set()  # (firings, columns) already logged by this process


def read_as_panorama(path: Path, sensor: Sensor) -> tuple[np.ndarray, bool, int]:
    """A scan file as a (2, H, W) panorama, whether it had reflectance, and how many NaN / inf
    points were dropped: preprocessed panoramas are read as they are, point clouds (and
    organised H x W x >=3 arrays) are projected."""
    if path.suffix.lower() in (".npy", ".npz"):
        shape = None
        if path.suffix.lower() == ".npy":
            try:
                shape = np.load(path, mmap_mode="r", allow_pickle=False).shape
            except Exception as exc:
                raise ScanError(f"{path}: cannot read ({type(exc).__name__}: {exc})") from exc
        is_points = shape is not None and (len(shape) == 2 and shape[1] >= 3 or
                                           len(shape) == 3 and shape[2] >= 3 and shape[0] > 4)
        if not is_points:
            pano = read_panorama(path, sensor.height, sensor.width)
            out = np.zeros((2, sensor.height, sensor.width), np.float32)
            out[: min(2, len(pano))] = pano[:2]
            return out, len(pano) >= 2, 0
    scan = load_scan(path, n_rings=sensor.n_rings)
    if scan.firings and abs(scan.firings - sensor.n_columns) > 0.1 * sensor.n_columns:
        # The azimuth grid is the recording's (nuScenes spins at 20 Hz: 1,084 firings a turn,
        # not the 2,166 of 10 Hz): on a grid twice as fine every other column is empty, and
        # the resize to the model's width would average depths with those holes.
        if (scan.firings, sensor.n_columns) not in _TOLD:
            _TOLD.add((scan.firings, sensor.n_columns))
            log.info("%s: %d firings per turn: projected on %d columns, not sensor.n_columns=%d",
                     path, scan.firings, scan.firings, sensor.n_columns)
        sensor = replace(sensor, n_columns=scan.firings)
    return to_panorama(scan.points, sensor, rows=scan.rows), scan.has_intensity, scan.n_dropped


def read_input(path: str | Path, hp: dict, sensor: Sensor | None = None) -> torch.Tensor:
    """A scan or panorama file as the model's input (C, 32, 384)."""
    sensor = sensor or Sensor()
    pano, has_reflectance, _ = read_as_panorama(Path(path), sensor)
    channels = CHANNELS[hp.get("modality") or "depth"]
    if 1 in channels and not has_reflectance:
        raise ScanError(f"{path}: has no reflectance, but the model was trained on "
                        f"{hp.get('modality')}")
    return torch.from_numpy(np.ascontiguousarray(pano[channels]))


def expand_inputs(spec: str) -> list[Path]:
    """A file, a directory (searched recursively) or a glob pattern."""
    p = Path(spec)
    suffixes = set(SCAN_SUFFIXES) | set(PANORAMA_SUFFIXES)
    if p.is_dir():
        files = sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in suffixes)
    elif p.is_file():
        files = [p]
    else:
        files = sorted(Path(f) for f in glob.glob(spec, recursive=True) if Path(f).is_file())
    if not files:
        raise ConfigError(f"input={spec}: no scan files found")
    return files
