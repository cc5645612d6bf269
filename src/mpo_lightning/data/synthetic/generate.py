"""A synthetic MPO as scan files in the dataset layout (``<out>/<category>/set<NN>/scan<NNNNN>.pcd``
with intensity), in parallel with a progress bar (the command: ``python -m mpo_lightning.generate``)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ... import CATEGORIES
from ..building import run_jobs
from .simulator import scans_per_set


def write_pcd(path: Path, points: np.ndarray) -> None:
    """Binary PCD with x y z intensity, written beside and renamed into place."""
    import open3d as o3d
    import open3d.core as o3c

    pcd = o3d.t.geometry.PointCloud()
    pcd.point.positions = o3c.Tensor(np.ascontiguousarray(points[:, :3]))
    pcd.point.intensity = o3c.Tensor(np.ascontiguousarray(points[:, 3:4]))
    tmp = path.with_name(f".{path.stem}.tmp.pcd")
    if not o3d.t.io.write_point_cloud(str(tmp), pcd, write_ascii=False):
        raise OSError(f"{path}: Open3D could not write the scan")
    os.replace(tmp, path)


def _write_set(out: Path, category: str, set_index: int, n: int, seed: int):
    from .simulator import simulate_scan

    folder = out / category / f"set{set_index + 1:02d}"
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        write_pcd(folder / f"scan{i:05d}.pcd", simulate_scan(category, set_index, i, seed))
    return [None] * n, None


def write_scan_files(out: Path, preset: str = "tiny", seed: int = 0, workers: int = 0) -> Path:
    counts = scans_per_set(preset)
    jobs = [(Path(out), c, s, int(counts[ci, s]), seed)
            for ci, c in enumerate(CATEGORIES) for s in range(counts.shape[1])]
    run_jobs(_write_set, jobs, workers or min(os.cpu_count() or 1, 8), f"writing {out}",
             int(counts.sum()))
    return Path(out)
