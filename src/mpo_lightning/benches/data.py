"""The data benches: projection (against the per-point loop), the simulator, the cache, its
checksum, the readers and the GIST baseline's memory."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..data.projection import HDL32E, Sensor, resize_bilinear, to_panorama
from . import register
from .timing import best_of, shared_dir


def project_loop(points: np.ndarray, sensor: Sensor = HDL32E, fast: bool = False) -> np.ndarray:
    """Reference: one point at a time in Python, as the textbook loop over the array's rows
    (``fast=True``: over ``tolist()`` with ``math``, the quickest pure-Python form)."""
    full = np.zeros((2, sensor.n_rings, sensor.n_columns), np.float32)
    spacing = (sensor.fov_up - sensor.fov_down) / (sensor.n_rings - 1)
    rows = points.tolist() if fast else points
    sqrt, asin, atan2, degrees = ((math.sqrt, math.asin, math.atan2, math.degrees) if fast else
                                  (np.sqrt, np.arcsin, np.arctan2, np.degrees))
    for x, y, z, i in rows:
        r = sqrt(x * x + y * y + z * z)
        if not sensor.min_range <= r < sensor.max_range:
            continue
        row = round(float((sensor.fov_up - degrees(asin(z / r))) / spacing))
        if not 0 <= row < sensor.n_rings:
            continue
        col = round(float((degrees(atan2(x, y)) - 180.0) * sensor.n_columns / 360.0)) % sensor.n_columns
        d = r / sensor.max_range
        if full[0, row, col] == 0 or d < full[0, row, col]:
            full[0, row, col] = d
            full[1, row, col] = min(i / sensor.max_intensity, 1.0)
    return resize_bilinear(full, sensor.height, sensor.width)


def project_argsort(points: np.ndarray, sensor: Sensor = HDL32E) -> np.ndarray:
    """Reference: the usual NumPy idiom (sort far-to-near, let the last write win)."""
    xyz, inten = points[:, :3], points[:, 3]
    r = np.linalg.norm(xyz, axis=1)
    keep = (r >= sensor.min_range) & (r < sensor.max_range)
    spacing = (sensor.fov_up - sensor.fov_down) / (sensor.n_rings - 1)
    row = np.rint((sensor.fov_up - np.degrees(np.arcsin(xyz[:, 2] / np.where(keep, r, 1)))) / spacing)
    col = np.rint((np.degrees(np.arctan2(xyz[:, 0], xyz[:, 1])) - 180) * sensor.n_columns / 360)
    keep &= (row >= 0) & (row < sensor.n_rings)
    row, col, r, inten = row[keep].astype(int), col[keep].astype(int) % sensor.n_columns, r[keep], inten[keep]
    order = np.argsort(-r, kind="stable")
    full = np.zeros((2, sensor.n_rings, sensor.n_columns), np.float32)
    full[0, row[order], col[order]] = r[order] / sensor.max_range
    full[1, row[order], col[order]] = np.clip(inten[order] / sensor.max_intensity, 0, 1)
    return resize_bilinear(full, sensor.height, sensor.width)


@register("projection", goals={
    "projection_ms_per_scan": ("<=", 1.0),
    "projection_speedup_vs_loop": (">=", 200.0),
})
def bench_projection() -> dict:
    from ..data.synthetic.simulator import simulate_scan

    pts = simulate_scan("urban", 0, 0)
    extra = simulate_scan("forest", 0, 0)  # pad to the 70k points of a full HDL-32E sweep
    pts = np.concatenate([pts, extra])[:70_000]
    fast = best_of(lambda: to_panorama(pts), 7, 50)
    ref_sort = best_of(lambda: project_argsort(pts), 3, 10)
    ref_loop = best_of(lambda: project_loop(pts), 1, 1)
    ref_fast_loop = best_of(lambda: project_loop(pts, fast=True), 1, 2)
    agree = float(np.abs(to_panorama(pts) - project_loop(pts, fast=True)).max())
    return {"projection_ms_per_scan": fast * 1e3, "projection_argsort_ms": ref_sort * 1e3,
            "projection_loop_ms": ref_loop * 1e3, "projection_speedup_vs_loop": ref_loop / fast,
            "projection_speedup_vs_argsort": ref_sort / fast,
            "projection_tolist_loop_ms": ref_fast_loop * 1e3,
            "projection_max_abs_diff_vs_loop": agree, "projection_points": len(pts)}


@register("simulator", goals={
    "simulator_scans_per_s": (">=", 50.0),
})
def bench_simulator() -> dict:
    from ..data.synthetic.simulator import simulate_scan

    simulate_scan("residential", 0, 0)  # the area's mesh is built once per set
    n = 60
    t = time.perf_counter()
    for i in range(1, n + 1):
        to_panorama(simulate_scan("residential", 0, i))
    return {"simulator_scans_per_s": n / (time.perf_counter() - t)}


@register("cache", goals={
    "cache_bytes_per_scan": ("<=", 52000.0),
    "cache_load_scans_per_s": (">=", 10000.0),
})
def bench_cache() -> dict:
    from ..data.cache import load_cache
    from ..runs.config import compose_train, datamodule

    dm = datamodule(compose_train(["data.preset=quick"]))  # the cache training uses
    dm.prepare_data()
    path = dm.cache_path
    n = len(load_cache(path).source)
    size = (path / "panoramas.npy").stat().st_size
    load_cache(path)  # warm the page cache: the figure is the loader's, not the disk's
    t = best_of(lambda: np.ascontiguousarray(load_cache(path).panoramas), 3, 3)
    return {"cache_bytes_per_scan": size / n, "cache_load_scans_per_s": n / t, "cache_scans": n}


FULL_MPO_SCANS = 34_200  # the Sparse MPO


@register("checksum")
def bench_checksum() -> dict:
    """What checking a cache's BLAKE2b costs, on the ``small`` cache, beside loading it, and
    projected on a full-size cache (34,200 scans) at the same rates."""
    from ..data.cache import content_checksum, load_cache
    from ..runs.config import compose_train, datamodule

    dm = datamodule(compose_train(["data.preset=small"]))
    dm.prepare_data()
    file = dm.cache_path / "panoramas.npy"
    size, n = file.stat().st_size, len(load_cache(dm.cache_path).source)
    content_checksum(file)  # warm the page cache: the figure is the hash's, not the disk's
    check = best_of(lambda: content_checksum(file), 3, 1)
    load = best_of(lambda: np.ascontiguousarray(np.load(file)), 3, 1)
    full = FULL_MPO_SCANS * size / n
    return {"checksum_small_s": check, "checksum_gb_per_s": size / check / 1e9,
            "checksum_over_load": check / load, "checksum_full_projected_s": check * full / size,
            "load_full_projected_s": load * full / size}


@register("readers", goals={
    "nuscenes_read_ms": ("<=", 1.0),
    "pcap_rotations_per_s": (">=", 100.0),
    "bag_scans_per_s": (">=", 200.0),
})
def bench_readers(shared: str | None = None) -> dict:
    """Real LiDAR in, one thread: ms per nuScenes ``.pcd.bin`` read, rotations per second
    from the Velodyne pcap, and scans per second from a ROS 1 bag written from its rotations
    (``../shared/real/``, or $MPO_SHARED_DIR/real)."""
    import tempfile

    from ..data.io import load_scan
    from ..data.recordings import read_sequence, write_bag

    real = shared_dir(shared) / "real"
    nuscenes, pcap = real / "nuscenes_n015_lidar_top.pcd.bin", real / "hdl32e_road.pcap"
    if not (nuscenes.is_file() and pcap.is_file()):
        raise FileNotFoundError(f"{real}: the real scans are not there (set MPO_SHARED_DIR)")
    out = {"nuscenes_read_ms": 1000 * best_of(lambda: load_scan(nuscenes), 5, 50)}
    recording = read_sequence(pcap)
    rotations = list(recording)
    out["pcap_rotations_per_s"] = len(rotations) / best_of(lambda: list(recording), 3, 5)
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_bag(Path(tmp) / "drive.bag", rotations * 8)
        from_bag = read_sequence(bag)
        out["bag_scans_per_s"] = len(rotations) * 8 / best_of(lambda: list(from_bag), 3, 2)
    return out


@register("gist", goals={
    "gist_peak_growth_ratio": ("<=", 1.5),
})
def bench_gist(sizes: tuple[int, ...] = (64, 1024)) -> dict:
    """GIST's peak memory (tracemalloc, which sees NumPy's buffers) for two numbers of images:
    in chunks it does not grow with the dataset (all at once it took ~7 MB per scan)."""
    import tracemalloc

    from ..paper.baselines import gist_features

    rng = np.random.default_rng(0)
    out = {}
    for n in sizes:
        images = rng.random((n, 32, 384), dtype=np.float32)
        gist_features(images[:2])  # the filter bank is built once per process
        tracemalloc.start()
        t = time.perf_counter()
        gist_features(images)
        seconds = time.perf_counter() - t
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        out[f"gist_peak_mb_{n}_images"] = peak / 2**20
        out["gist_s_per_1000_images"] = seconds / n * 1000
    first, last = (out[f"gist_peak_mb_{n}_images"] for n in (sizes[0], sizes[-1]))
    out["gist_peak_growth_ratio"] = last / first
    return out
