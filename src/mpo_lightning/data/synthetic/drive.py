"""A simulated drive through several places as a KITTI sequence folder, which ``predict`` reads
as one recording (the command: ``python -m mpo_lightning.drive``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ...core.io import atomic_write_text
from .simulator import simulate_scan


def write_drive(out: Path, places: list[str], scans: int = 20, set_index: int = 0,
                hz: float = 2.0, first_scan: int = 200, seed: int = 0) -> Path:
    """The drive's folder; scans are numbered from ``first_scan`` of each area (poses the
    datasets' presets do not hold)."""
    velodyne = Path(out) / "velodyne"
    velodyne.mkdir(parents=True, exist_ok=True)
    k = 0
    for place in tqdm(places, desc="simulated drive", unit="place"):
        for i in range(scans):
            points = simulate_scan(place, set_index, first_scan + i, seed).astype(np.float32)
            points[:, 3] /= 255.0  # KITTI's reflectance is 0-1
            tmp = velodyne / f".{k:06d}.bin.tmp"
            points.tofile(tmp)
            tmp.replace(velodyne / f"{k:06d}.bin")
            k += 1
    atomic_write_text(Path(out) / "times.txt", "".join(f"{t / hz:.6e}\n" for t in range(k)))
    return Path(out)
