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
from .io import PANORAMA_SUFFIXES, SCAN_SUFFIXES, Scan, load_scan, read_panorama
from .projection import Sensor, to_grid, to_panorama
from .recordings import RECORDING_SUFFIXES, is_recording, read_sequence
from .sensors import HDL32E, make_sensor

CHANNELS = {"depth": [0], "reflectance": [1], "both": [0, 1]}
REFLECTANCE = ("raw", "rank")  # data.reflectance: as the sensor reports it, or its per-scan rank
log = logging.getLogger(__name__)
_TOLD: set = set()  # (firings, columns) already logged by this process


def read_as_panorama(path: Path, sensor: Sensor, intensity_scale: float | str = "auto"
                     ) -> tuple[np.ndarray, bool, int, str]:
    """A scan file as a (2, H, W) panorama, whether it had reflectance, how many NaN / inf
    points were dropped, and what was assumed (format, intensity scale, rows): preprocessed
    panoramas are read as they are, point clouds (and organised H x W x >=3 arrays) are
    projected."""
    if path.suffix.lower() in (".npy", ".npz"):
        if not is_point_array(path):
            pano = read_panorama(path, sensor.height, sensor.width)
            out = np.zeros((2, sensor.height, sensor.width), np.float32)
            out[: min(2, len(pano))] = pano[:2]
            return out, len(pano) >= 2, 0, "panorama (read as stored)"
    scan = load_scan(path, n_rings=sensor.n_rings, intensity_scale=intensity_scale)
    pano = scan_panorama(scan, sensor, path)
    return pano, scan.has_intensity, scan.n_dropped, assumptions(scan, sensor)


def is_point_array(path: Path) -> bool:
    """A ``.npy`` of points (N x >=3) or an organised cloud (H x W x >=3), not a panorama."""
    if path.suffix.lower() != ".npy":
        return False
    try:
        shape = np.load(path, mmap_mode="r", allow_pickle=False).shape
    except Exception as exc:
        raise ScanError(f"{path}: cannot read ({type(exc).__name__}: {exc})") from exc
    return len(shape) == 2 and shape[1] >= 3 or len(shape) == 3 and shape[2] >= 3 and shape[0] > 4


def assumptions(scan: Scan, sensor: Sensor) -> str:
    """What a projection of ``scan`` assumed, in one line (logged once per kind of file)."""
    by_ring = scan.rows is not None and sensor.rows != "elevation"
    rows = scan.ring if by_ring else "elevation"
    columns = "firing" if _uses_firings(scan, sensor) else "azimuth"
    return (f"{scan.format}; intensity {scan.intensity_rule}; rows from {rows}; columns from "
            f"{columns}; sensor {sensor.name}")


def projection_sensor(scan: Scan, sensor: Sensor, path) -> Sensor:
    """The sensor with the scan's own azimuth grid: one column per firing where the scan says
    each point's firing, or where its firings per turn differ from ``n_columns`` by more than
    10 % (nuScenes spins at 20 Hz: 1,084 firings a turn, not the 2,166 of 10 Hz; on a grid
    twice as fine every other column is empty, and the resize to the model's width would
    average depths with those holes). Scans with rings say their firings (most points one
    ring holds)."""
    firings = scan.firings
    if firings is None and scan.rows is not None and len(scan.rows):
        firings = int(np.bincount(scan.rows).max())
        if firings >= 0.9 * sensor.n_columns:
            return sensor  # a turn as fine as the grid, or dual returns: keep the grid
    organised = _uses_firings(scan, sensor)
    if firings and firings != sensor.n_columns and (
            organised or abs(firings - sensor.n_columns) > 0.1 * sensor.n_columns):
        if (firings, sensor.n_columns) not in _TOLD:
            _TOLD.add((firings, sensor.n_columns))
            log.info("%s: %d firings per turn: projected on %d columns, not sensor.n_columns=%d",
                     path, firings, firings, sensor.n_columns)
        return replace(sensor, n_columns=firings)
    return sensor


def _uses_firings(scan: Scan, sensor: Sensor) -> bool:
    return scan.columns is not None and scan.firings is not None and sensor.rows != "elevation"


def panorama(points, sensor: Sensor = HDL32E, rows: np.ndarray | None = None,
             columns: np.ndarray | None = None) -> np.ndarray:
    """:func:`~.projection.to_panorama` (``mpo_lightning.data.to_panorama``), which also takes a
    read :class:`~.io.Scan` (``to_panorama(load_scan(path))``): projected as training data and
    ``predict`` project one, rows from its ring ids and columns from its firings where it has
    them. Prefer that to its bare ``scan.points``: on the 20 Hz nuScenes scan, binning rows by
    elevation leaves 4.1 % of the pixels empty between two returns of their row, against 1.4 %
    from rings and firings."""
    if isinstance(points, Scan):
        if rows is not None or columns is not None:
            raise ValueError("to_panorama(scan): the scan's own rings and firings are used; "
                             "give rows= and columns= with an array of points only")
        return scan_panorama(points, sensor, "scan")
    return to_panorama(points, sensor, rows, columns)


def scan_panorama(scan: Scan, sensor: Sensor, path, full_grid: bool = False) -> np.ndarray:
    """A read scan projected as training data is: rows from its ring and columns from its
    firings unless ``sensor.rows=elevation`` (then both from the point's direction), on its
    own azimuth grid. ``full_grid``: the grid before the resize (:func:`to_grid`)."""
    if sensor.rows == "ring" and scan.rows is None:
        raise ScanError(f"{path}: no ring field, but sensor.rows=ring (use auto or elevation)")
    rows = None if sensor.rows == "elevation" else scan.rows
    columns = scan.columns if _uses_firings(scan, sensor) else None
    project = to_grid if full_grid else to_panorama
    return project(scan.points, projection_sensor(scan, sensor, path), rows=rows, columns=columns)


def read_input(path: str | Path, hp: dict, sensor: Sensor | None = None) -> torch.Tensor:
    """A scan or panorama file as the model's input (C, 32, 384), projected with the sensor
    and intensity scale the checkpoint was trained with."""
    sensor = make_sensor(sensor or hp.get("input_sensor"))
    pano, has_reflectance, _, _ = read_as_panorama(Path(path), sensor,
                                                   hp.get("input_intensity_scale", "auto"))
    return model_input(pano, has_reflectance, hp, path)


def recording_inputs(path: Path, hp: dict, every_n: int = 1, topic: str | None = None,
                     sensor: Sensor | None = None):
    """(name, model input, time in seconds) of every ``every_n``-th rotation of a recording:
    ``<path>#<k>``, projected with ``sensor`` (default: the checkpoint's)."""
    sensor = make_sensor(sensor or hp.get("input_sensor"))
    recording = read_sequence(path, topic, every_n, hp.get("input_intensity_scale", "auto"),
                              sensor.n_rings)
    for scan in recording:
        pano = scan_panorama(scan, sensor, path)
        yield (f"{path}#{recording.n_rotations - 1}", model_input(pano, scan.has_intensity, hp, path),
               scan.timestamp)


def model_input(pano: np.ndarray, has_reflectance: bool, hp: dict, path) -> torch.Tensor:
    """A (2, H, W) panorama as the checkpoint's input: its channels, and its reflectance on
    the scale it was trained on (``input_reflectance``)."""
    channels = CHANNELS[hp.get("modality") or "depth"]
    if 1 in channels and not has_reflectance:
        raise ScanError(f"{path}: has no reflectance, but the model was trained on "
                        f"{hp.get('modality')}")
    if 1 in channels and check_reflectance(hp.get("input_reflectance", "raw")) == "rank":
        pano = rank_reflectance(pano[None])[0]
    return torch.from_numpy(np.ascontiguousarray(pano[channels]))


def check_reflectance(mode: str) -> str:
    if mode not in REFLECTANCE:
        raise ConfigError(f"data.reflectance={mode!r}: choose {' or '.join(REFLECTANCE)}")
    return mode


def rank_reflectance(panos: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(N, 2, H, W) panoramas with each scan's reflectance replaced by its rank among that
    scan's returns, in (0, 1): the fraction of returns darker than it (ties count half), so
    that a KITTI remission (median 0.30), an HDL-32E's raw strength (median ~0.03) and the
    simulator's meet on one scale. No-return pixels (depth 0) stay 0. One sort per chunk of
    scans: each scan's values are offset by 4 x its index, so that they sort apart."""
    out = np.array(panos, dtype=np.float32, copy=True)
    for start in range(0, len(out), chunk):
        depth, refl = out[start:start + chunk, 0], out[start:start + chunk, 1]
        n, hw = len(depth), depth[0].size
        returns = depth.reshape(n, hw) > 0
        offset = 4.0 * np.arange(n)[:, None]
        keys = np.where(returns, offset + np.clip(refl.reshape(n, hw), 0, 1), offset + 3.0)
        ordered = np.sort(keys, axis=None)
        below = np.searchsorted(ordered, keys, "left") + np.searchsorted(ordered, keys, "right")
        first = np.searchsorted(ordered, offset, "left")  # where each scan's keys begin
        counts = np.maximum(returns.sum(1, keepdims=True), 1)
        ranks = (below - 2 * first) / (2.0 * counts)
        refl[...] = np.where(returns, ranks, 0.0).reshape(refl.shape)
    return out.astype(panos.dtype, copy=False)


def expand_inputs(spec: str) -> list[Path]:
    """A file, a directory (searched recursively) or a glob pattern: scan files and
    recordings (a ROS 2 bag folder counts once, by its storage file; a KITTI sequence folder,
    ``velodyne/`` with ``times.txt``, is one drive)."""
    p = Path(spec)
    if p.is_dir() and is_recording(p):
        return [p]
    suffixes = set(SCAN_SUFFIXES) | set(PANORAMA_SUFFIXES) | set(RECORDING_SUFFIXES)
    if p.is_dir():
        files = sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in suffixes)
    elif p.is_file():
        files = [p]
    else:
        files = sorted(Path(f) for f in glob.glob(spec, recursive=True) if Path(f).is_file())
    if not files:
        raise ConfigError(f"input={spec}: no scan files found")
    return files
