"""Readers: point clouds (.pcd .ply .bin .npy) and preprocessed panoramas (.npy .npz)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import ScanError

log = logging.getLogger(__name__)

SCAN_SUFFIXES = (".pcd", ".ply", ".bin", ".npy")
PANORAMA_SUFFIXES = (".npy", ".npz")
_INTENSITY_FIELDS = ("intensity", "intensities", "reflectance", "remission", "scalar_intensity",
                     "reflectivity", "i")
_RING_FIELDS = ("ring", "laser_id", "channel")  # laser index, 0 = the lowest beam


@dataclass
class Scan:
    """A point cloud: ``points`` (N, 4) x y z intensity; ``rows`` the laser row of each point
    (0 = top beam) when the file says so; ``n_dropped`` NaN / inf points removed;
    ``n_no_returns`` points at exactly (0, 0, 0), a driver's placeholder for a missing return,
    removed; ``format`` what the file was read as; ``firings`` the firings per turn where the
    file says so (a 20 Hz recording has half the columns of a 10 Hz one)."""

    points: np.ndarray
    rows: np.ndarray | None = None
    has_intensity: bool = True
    n_dropped: int = 0
    n_no_returns: int = 0
    format: str = ""
    firings: int | None = None


def read_scan(path: str | Path, require_intensity: bool = False) -> np.ndarray:
    """Read a scan as float32 (N, 4): x, y, z in metres and raw intensity."""
    return load_scan(path, require_intensity=require_intensity).points


def load_scan(path: str | Path, require_intensity: bool = False, n_rings: int = 32) -> Scan:
    """Like :func:`read_scan`, keeping the ring field and the count of dropped points."""
    path = Path(path)
    if not path.is_file():
        raise ScanError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise ScanError(f"{path}: empty file")
    suffix = path.suffix.lower()
    try:
        if suffix in (".pcd", ".ply"):
            scan = _read_open3d(path, n_rings)
        elif path.name.lower().endswith(".pcd.bin"):
            scan = _read_nuscenes(path, n_rings)
        elif suffix == ".bin":
            scan = _read_bin(path)
        elif suffix == ".npy":
            scan = _read_npy(path)
        else:
            raise ScanError(
                f"{path}: unknown scan suffix {suffix!r} (expected one of {', '.join(SCAN_SUFFIXES)})"
            )
    except ScanError:
        raise
    except Exception as exc:  # any reader failure on garbage bytes becomes one clear error
        raise ScanError(f"{path}: cannot read scan ({type(exc).__name__}: {exc})") from exc
    if require_intensity and not scan.has_intensity:
        raise ScanError(f"{path}: no intensity field, but the reflectance modality needs one")
    finite = np.isfinite(scan.points).all(axis=1)
    if not finite.all():
        scan.n_dropped = int((~finite).sum())
        scan.points = scan.points[finite]
        scan.rows = None if scan.rows is None else scan.rows[finite]
        log.debug("%s: dropped %d NaN/inf points", path, scan.n_dropped)
    return scan


def _pcd_header_points(path: Path) -> int | None:
    """POINTS from a PCD header, to catch truncation that Open3D reads silently short."""
    with open(path, "rb") as f:
        for _ in range(32):
            line = f.readline()
            if not line:
                break
            if line.startswith(b"POINTS"):
                return int(line.split()[1])
            if line.startswith(b"DATA"):
                break
    return None


def _read_open3d(path: Path, n_rings: int) -> Scan:
    import open3d as o3d

    if path.suffix.lower() == ".pcd":
        expected = _pcd_header_points(path)
        if expected is None:
            raise ScanError(f"{path}: not a PCD file (no POINTS line in its header)")
    else:
        with open(path, "rb") as f:
            if not f.read(3) == b"ply":
                raise ScanError(f"{path}: not a PLY file")
        expected = None
    # The tensor API keeps custom fields such as intensity and ring; the legacy API drops them.
    pcd = o3d.t.io.read_point_cloud(str(path))
    if "positions" not in pcd.point or len(pcd.point["positions"]) == 0:
        raise ScanError(f"{path}: no points could be read (truncated or garbled file?)")
    xyz = pcd.point["positions"].numpy().astype(np.float32, copy=False).reshape(-1, 3)
    if expected is not None and len(xyz) != expected:
        raise ScanError(f"{path}: truncated: header says {expected} points, read {len(xyz)}")
    field = next((k for k in _INTENSITY_FIELDS if k in pcd.point), None)
    if field is not None:
        intensity = pcd.point[field].numpy().astype(np.float32).reshape(len(xyz), -1)[:, 0]
    else:
        intensity = np.zeros(len(xyz), np.float32)
    ring_field = next((k for k in _RING_FIELDS if k in pcd.point), None)
    rows = None
    if ring_field is not None:
        ring = pcd.point[ring_field].numpy().reshape(-1).astype(np.int64)
        rows = (n_rings - 1) - ring  # Velodyne drivers count rings from the lowest beam up
    points = np.column_stack([xyz, intensity]).astype(np.float32, copy=False)
    scan = Scan(points, rows=rows, has_intensity=field is not None,
                format=f"{path.suffix.lower()[1:].upper()} (intensity: {field or 'none'}, "
                       f"ring: {ring_field or 'none'})")
    return _drop_placeholders(scan)


def _drop_placeholders(scan: Scan) -> Scan:
    """Points at exactly (0, 0, 0) are no-returns that a driver kept in place, not returns at
    0 m: they are removed and counted."""
    placeholder = ~np.any(scan.points[:, :3] != 0, axis=1)
    if placeholder.any():
        scan.n_no_returns = int(placeholder.sum())
        scan.points = scan.points[~placeholder]
        scan.rows = None if scan.rows is None else scan.rows[~placeholder]
    return scan


def _read_nuscenes(path: Path, n_rings: int) -> Scan:
    """nuScenes ``LIDAR_TOP`` ``.pcd.bin``: float32 N x 5 (x, y, z, intensity 0-255, ring with
    0 = the lowest laser), the HDL-32E's ring id kept as each point's row."""
    size = path.stat().st_size
    if size % 20:
        raise ScanError(f"{path}: {size} bytes is not a multiple of 20 (nuScenes .pcd.bin: float32 "
                        "x y z intensity ring)")
    data = np.fromfile(path, dtype="<f4").reshape(-1, 5)
    ring = data[:, 4]
    if not np.isfinite(ring).all() or ring.min() < 0 or ring.max() >= n_rings or (ring % 1).any():
        raise ScanError(f"{path}: its 5th column is not a ring id in 0..{n_rings - 1} "
                        "(not a nuScenes .pcd.bin of a 32-beam sensor)")
    rows = (n_rings - 1) - ring.astype(np.int64)
    per_ring = np.bincount(rows, minlength=n_rings)
    firings = int(per_ring[0]) if (per_ring == per_ring[0]).all() else None  # one point per laser
    return Scan(np.ascontiguousarray(data[:, :4]), rows=rows, firings=firings,
                format=f"nuScenes .pcd.bin (intensity 0-255, ring; {firings or '?'} firings per turn)")


def _read_bin(path: Path) -> Scan:
    size = path.stat().st_size
    if size % 16:
        raise ScanError(f"{path}: {size} bytes is not a multiple of 16 (float32 x y z intensity)")
    points = np.fromfile(path, dtype="<f4").reshape(-1, 4).copy()
    intensity = points[:, 3][np.isfinite(points[:, 3])]
    if intensity.size and 0 < intensity.max() <= 1.0:
        # KITTI stores reflectance in [0, 1]; read as 0-255 it would leave the reflectance
        # channel at ~0. A Velodyne scan on 0-255 has returns far above 1.
        points[:, 3] *= 255.0
        log.info("%s: intensity in [0, 1] (KITTI reflectance): scaled to 0-255", path)
        return Scan(points, format="KITTI .bin (float32 x y z reflectance in [0, 1], scaled to 0-255)")
    return Scan(points, format="KITTI-layout .bin (float32 x y z intensity 0-255)")


def _read_npy(path: Path) -> Scan:
    array = np.load(path, allow_pickle=False)
    if not np.issubdtype(array.dtype, np.number):
        raise ScanError(f"{path}: dtype {array.dtype} is not numeric")
    if array.ndim == 2 and array.shape[1] >= 3:
        points, rows = array, None
    elif array.ndim == 3 and array.shape[2] >= 3:
        # An organised cloud H x W x (x, y, z[, reflectance]): its rows are the laser rows.
        h, w, c = array.shape
        points, rows = array.reshape(h * w, c), np.repeat(np.arange(h), w)
    else:
        raise ScanError(f"{path}: shape {array.shape} is neither N x >=3 points nor H x W x >=3")
    has_intensity = points.shape[1] >= 4
    if not has_intensity:
        points = np.column_stack([points, np.zeros(len(points))])
    scan = Scan(points[:, :4].astype(np.float32), rows=rows, has_intensity=has_intensity,
                format=f".npy {'organised H x W' if rows is not None else 'N'} x {array.shape[-1]}")
    return _drop_placeholders(scan)


def read_panorama(path: str | Path, height: int = 32, width: int = 384) -> np.ndarray:
    """Read a preprocessed panorama as float32 (C, height, width), values in [0, 1].

    Accepts H x W x C and C x H x W arrays (C <= 4) in ``.npy`` or ``.npz`` (first array or
    the key ``panorama``); other widths are resized bilinearly, as the paper does.
    """
    from .projection import resize_bilinear

    path = Path(path)
    if not path.is_file():
        raise ScanError(f"{path}: no such file")
    try:
        if path.suffix.lower() == ".npz":
            with np.load(path, allow_pickle=False) as z:
                key = "panorama" if "panorama" in z.files else z.files[0]
                array = z[key]
        elif path.suffix.lower() == ".npy":
            array = np.load(path, allow_pickle=False)
        else:
            raise ScanError(f"{path}: unknown panorama suffix {path.suffix!r} (expected .npy/.npz)")
    except ScanError:
        raise
    except Exception as exc:
        raise ScanError(f"{path}: cannot read panorama ({type(exc).__name__}: {exc})") from exc
    if array.ndim == 2:
        array = array[None]
    if array.ndim != 3:
        raise ScanError(f"{path}: panorama must be 2-D or 3-D, got shape {array.shape}")
    if array.shape[0] > 4 and array.shape[2] <= 4:
        array = np.moveaxis(array, 2, 0)  # H x W x C -> C x H x W
    if array.shape[0] > 4:
        raise ScanError(f"{path}: shape {array.shape}: expected H x W x C or C x H x W, C <= 4")
    array = array.astype(np.float32)
    if not np.isfinite(array).all():
        raise ScanError(f"{path}: panorama holds NaN or inf")
    if array.min() < 0 or array.max() > 1:
        raise ScanError(
            f"{path}: values in [{array.min():.3g}, {array.max():.3g}]; a panorama must be "
            "scaled to [0, 1] (range / max range, intensity / max intensity)"
        )
    if array.shape[1:] != (height, width):
        array = resize_bilinear(array, height, width)
    return array
