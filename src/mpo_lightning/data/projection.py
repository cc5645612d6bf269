"""Cylindrical projection of a point cloud onto a panorama: depth and intensity channels."""

from __future__ import annotations

import threading
from functools import lru_cache

import numpy as np

from .sensors import HDL32E, SENSORS, Sensor, make_sensor  # noqa: F401  (re-exported)

_EMPTY = np.iinfo(np.uint64).max


class _Scratch(threading.local):
    """Per-thread buffers reused across calls. A 70k-point scan needs ~2 MB of temporaries;
    glibc serves blocks that size with mmap, so allocating them per call page-faults them
    in every time, which cost more than the arithmetic."""

    def __init__(self):
        self.capacity = -1  # nothing allocated yet
        self.grids = {}

    def points(self, n: int):
        if n > self.capacity:
            self.capacity = max(n, 2 * self.capacity, 1)
            self.xyz = np.empty((3, self.capacity), np.float32)
            self.rng, self.row = np.empty((2, self.capacity), np.float32)
            self.key = np.empty((self.capacity, 2), np.float32)
            self.pix = np.empty(self.capacity, np.intp)
        return self.xyz[:, :n], self.rng[:n], self.row[:n], self.key[:n], self.pix[:n]

    def grid(self, sensor: Sensor):
        shape = (sensor.grid_rows, sensor.n_columns, sensor.width)
        if shape not in self.grids:
            self.grids[shape] = (np.empty(sensor.grid_rows * (sensor.n_columns + 1) + 2, np.uint64),
                                 np.empty((2, sensor.grid_rows, 2 * sensor.width), np.float32))
        return self.grids[shape]


_scratch = _Scratch()


def to_panorama(points, sensor: Sensor = HDL32E, rows: np.ndarray | None = None,
                columns: np.ndarray | None = None) -> np.ndarray:
    """Project (N, >=4) points to float32 (2, height, width): depth / max range and
    intensity / max intensity, 0 where there is no return.

    A read :class:`~mpo_lightning.data.io.Scan` projects with :func:`mpo_lightning.data.to_panorama`
    (:func:`~mpo_lightning.data.inputs.panorama`), which uses its rings and firings.

    Rows come from the beam elevation (bins centred on the beams) unless ``rows`` gives each
    point's laser row (0 = top beam). The nearest return wins each pixel; equal ranges go to
    the lower intensity, so the result does not depend on the point order. A sensor with more
    rings than output rows shares each row between the rings nearest to it in elevation; one
    with fewer is projected on its own rings and resized. ``columns`` (each point's firing,
    0 .. n_columns - 1) puts a firing's points in one column, turned so that the columns'
    azimuths match the points': on the sensor's own grid no two firings share a pixel.
    """
    if not isinstance(points, np.ndarray) and hasattr(points, "points"):  # a read Scan
        raise TypeError("projection.to_panorama projects arrays of points; a read scan projects "
                        "with mpo_lightning.data.to_panorama, which uses its rings and firings")
    grid, best = _scatter(points, sensor, rows, columns)
    _, image = _scratch.grid(sensor)
    # Decode only the columns that the bilinear resize reads. An empty pixel's halves are
    # NaN bits, which fmax turns into 0; so are NaN or negative intensities.
    taps, w0, w1 = _column_taps(sensor.n_columns, sensor.width)
    _decode(np.take(grid, taps, axis=1), sensor, image)
    out = image[..., :sensor.width] * w0
    out += image[..., sensor.width:] * w1
    out[0] *= np.float32(1.0 / sensor.max_range)
    out[1] *= np.float32(1.0 / sensor.max_intensity)
    if sensor.height != sensor.grid_rows:
        out = resize_bilinear(out, sensor.height, sensor.width)
    return out


def to_grid(points: np.ndarray, sensor: Sensor = HDL32E, rows: np.ndarray | None = None,
            columns: np.ndarray | None = None) -> np.ndarray:
    """The full-resolution grid (2, grid_rows, n_columns) that :func:`to_panorama` resizes:
    one pixel per ring and firing, where holes can be counted as the sensor left them."""
    grid, _ = _scatter(points, sensor, rows, columns)
    image = np.empty((2, sensor.grid_rows, sensor.n_columns), np.float32)
    _decode(grid[:, :sensor.n_columns], sensor, image)
    image[0] *= np.float32(1.0 / sensor.max_range)
    image[1] *= np.float32(1.0 / sensor.max_intensity)
    return image


def _decode(keys: np.ndarray, sensor: Sensor, image: np.ndarray) -> None:
    halves = np.ascontiguousarray(keys).view(np.float32).reshape(*keys.shape, 2)
    np.fmax(halves[..., 1], 0, out=image[0])
    np.fmax(halves[..., 0], 0, out=image[1])
    np.fmin(image[1], np.float32(sensor.max_intensity), out=image[1])


def _scatter(points: np.ndarray, sensor: Sensor, rows: np.ndarray | None,
             columns: np.ndarray | None = None):
    """The nearest return of every (row, column) as uint64 keys (grid_rows, n_columns + 1)."""
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] < 4:
        raise ValueError(f"points must be (N, >=4) x, y, z, intensity; got shape {points.shape}")
    if rows is not None:
        rows = np.asarray(rows)
        if len(rows) != len(points):
            raise ValueError(f"rows has {len(rows)} entries for {len(points)} points")
        if rows.size and (rows.min() < 0 or rows.max() >= sensor.n_rings):
            raise ValueError(f"rows in [{rows.min()}, {rows.max()}]: the sensor has "
                             f"{sensor.n_rings} rings (0 = top)")
    n_rows = sensor.grid_rows
    # Every step below is one pass over contiguous float32 (~0.01-0.05 ms at 70k points):
    # no compaction, no sort, no gather, no int64 arithmetic, no allocation.
    xyz, rng, row, key, pix = _scratch.points(len(points))
    np.copyto(xyz, points[:, :3].T)  # strided inputs would take atan2 off its SIMD loop
    x, y, z = xyz
    np.multiply(x, x, out=rng)
    np.multiply(y, y, out=row)
    rng += row
    np.multiply(z, z, out=row)
    rng += row
    np.sqrt(rng, out=rng)
    if rows is not None:
        np.copyto(row, rows if n_rows == sensor.n_rings else _ring_rows(sensor)[rows], casting="unsafe")
    elif sensor.beams is None or n_rows < sensor.n_rings:
        # evenly spaced rows over the field of view, bins centred on them
        rad_per_row = np.radians(sensor.fov_up - sensor.fov_down) / (n_rows - 1)
        with np.errstate(invalid="ignore", divide="ignore"):
            np.divide(z, rng, out=row)
            np.arcsin(row, out=row)
        row *= np.float32(-1.0 / rad_per_row)
        row += np.float32(np.radians(sensor.fov_up) / rad_per_row)
        np.rint(row, out=row)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            np.divide(z, rng, out=row)
            np.arcsin(row, out=row)
        np.copyto(row, _nearest_beam(row, sensor), casting="unsafe")

    # yaw = atan2(x, y) in (-pi, pi]; column 0 looks along yaw = 180 deg. Rounding can give
    # column n_columns (yaw = 180 deg exactly): each row has a spare column for it, folded
    # into column 0 after the scatter. The +1 makes room for spare slot 0 below.
    col = z  # z is spent
    np.arctan2(x, y, out=col)
    col *= np.float32(sensor.n_columns / (2 * np.pi))
    col += np.float32(sensor.n_columns / 2 + 1)
    if columns is not None:
        np.copyto(col, _firing_columns(col, rng, np.asarray(columns), sensor.n_columns), casting="unsafe")
    np.rint(col, out=col)

    # Flat index into [spare, n_rows x (n_columns + 1) pixels, spare]: points above the
    # field of view, out of range, or NaN go to slot 0, those below it to the last slot.
    stride = sensor.n_columns + 1
    n_pix = n_rows * stride
    row *= stride
    row += col
    with np.errstate(invalid="ignore"):
        bad = np.less(rng, np.float32(sensor.min_range))
        bad |= rng >= np.float32(sensor.max_range)
    np.copyto(row, -1, where=bad)
    np.fmax(row, 0, out=row)  # fmax/fmin, unlike clip, also send NaN to slot 0
    np.fmin(row, n_pix + 1, out=row)
    np.copyto(pix, row, casting="unsafe")

    # One scatter-min over a uint64 key whose high half is the range's float32 bits and low
    # half the intensity's: non-negative floats order like their bits, so the nearest return
    # wins and carries its own intensity, with no index and no gather.
    key[:, 1] = rng
    key[:, 0] = points[:, 3]
    best, _ = _scratch.grid(sensor)
    best.fill(_EMPTY)
    np.minimum.at(best, pix, key.view(np.uint64).reshape(-1))
    grid = best[1:n_pix + 1].reshape(n_rows, stride)
    np.minimum(grid[:, 0], grid[:, -1], out=grid[:, 0])
    return grid, best


def _firing_columns(azimuth_col: np.ndarray, rng: np.ndarray, firing: np.ndarray, n: int
                    ) -> np.ndarray:
    """Column (1-based, as the azimuth's) of each point from its firing index, turned by the
    circular median offset between the firings and the azimuths of returns beyond 2 m (near
    returns' azimuths are skewed by the lasers' offsets and motion compensation)."""
    if len(firing) and (firing.min() < 0 or firing.max() >= n):
        raise ValueError(f"columns in [{firing.min()}, {firing.max()}]: the grid has {n} columns")
    sample = np.flatnonzero(rng > 2.0)[::7]
    if sample.size == 0:
        return (firing + 1).astype(np.float32)
    diff = (azimuth_col[sample] - 1 - firing[sample]) % n
    ref = diff[0]
    offset = ref + np.median((diff - ref + n / 2) % n - n / 2)
    col = firing.astype(np.float32)  # small integers: exact in float32, and no int64 modulo
    col += np.float32(np.rint(offset) % n)
    col[col >= n] -= n
    col += 1
    return col


@lru_cache(maxsize=16)
def _ring_rows(sensor: Sensor) -> np.ndarray:
    """Output row of each ring where rings outnumber rows: the nearest by elevation."""
    rel = (sensor.fov_up - sensor.elevations) / (sensor.fov_up - sensor.fov_down)
    return np.rint(rel * (sensor.grid_rows - 1)).astype(np.float32)


@lru_cache(maxsize=16)
def _beam_edges(sensor: Sensor) -> tuple[np.ndarray, float, float]:
    asc = np.radians(sensor.elevations[::-1])
    mids = ((asc[1:] + asc[:-1]) / 2).astype(np.float32)
    return mids, float(asc[-1] + (asc[-1] - asc[-2]) / 2), float(asc[0] - (asc[1] - asc[0]) / 2)


def _nearest_beam(elevation: np.ndarray, sensor: Sensor) -> np.ndarray:
    """Row (0 = top) of the nearest beam for unevenly spaced beams; -1 above the field of view,
    n_rings below it."""
    mids, top, bottom = _beam_edges(sensor)
    row = (sensor.n_rings - 1) - np.searchsorted(mids, elevation).astype(np.float32)
    row[elevation > top] = -1
    row[elevation < bottom] = sensor.n_rings
    return row


@lru_cache(maxsize=16)
def _column_taps(n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Source columns of bilinear resampling, left taps then right taps, and their weights."""
    i0, i1, w1 = _linear_taps(n_in, n_out)
    return np.concatenate([i0, i1]), (1.0 - w1).astype(np.float32), w1


@lru_cache(maxsize=16)
def _linear_taps(n_in: int, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Source indices and weights of bilinear resampling (half-pixel centres, edges clamped),
    as ``cv2.resize(INTER_LINEAR)`` and ``F.interpolate(align_corners=False)`` do."""
    src = (np.arange(n_out) + 0.5) * (n_in / n_out) - 0.5
    src = np.clip(src, 0, n_in - 1)
    i0 = np.floor(src).astype(np.int64)
    i1 = np.minimum(i0 + 1, n_in - 1)
    w1 = (src - i0).astype(np.float32)
    return i0, i1, w1


def resize_bilinear(image: np.ndarray, height: int, width: int) -> np.ndarray:
    """Bilinear resize of a (C, H, W) array to (C, height, width), float32."""
    image = np.asarray(image, dtype=np.float32)
    if image.shape[2] != width:
        i0, i1, w1 = _linear_taps(image.shape[2], width)
        image = image[:, :, i0] * (1.0 - w1) + image[:, :, i1] * w1
    if image.shape[1] != height:
        i0, i1, w1 = _linear_taps(image.shape[1], height)
        w1 = w1[:, None]
        image = image[:, i0, :] * (1.0 - w1) + image[:, i1, :] * w1
    return np.ascontiguousarray(image, dtype=np.float32)


def beam_directions(sensor: Sensor = HDL32E, elevation_offsets: np.ndarray | None = None) -> np.ndarray:
    """Unit ray directions (n_rings * n_columns, 3) of the full beam grid, row-major;
    ``elevation_offsets``: degrees added to each ring's elevation (a unit's calibration)."""
    offsets = 0.0 if elevation_offsets is None else np.asarray(elevation_offsets, np.float64)
    el = np.radians(np.asarray(sensor.elevations) + offsets)[:, None]
    az = np.radians(sensor.azimuths)[None, :]
    d = np.stack(np.broadcast_arrays(np.cos(el) * np.sin(az), np.cos(el) * np.cos(az),
                                     np.sin(el)), axis=-1)
    return d.reshape(-1, 3).astype(np.float32)
