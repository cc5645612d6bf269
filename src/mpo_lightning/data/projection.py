"""Cylindrical projection of a point cloud onto a panorama: depth and intensity channels."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

_EMPTY = np.iinfo(np.uint64).max


@dataclass(frozen=True)
class Sensor:
    """Geometry of a spinning multi-beam LiDAR (defaults: Velodyne HDL-32E) and the output size.

    Azimuth follows the real Sparse MPO panoramas: column ``j`` looks along
    ``yaw = 360 * j / n_columns + 180`` degrees with ``yaw = atan2(x, y)``.
    """

    n_rings: int = 32
    fov_up: float = 10.67  # degrees, elevation of the top beam
    fov_down: float = -30.67  # degrees, elevation of the bottom beam
    n_columns: int = 2166
    max_range: float = 100.0  # metres
    max_intensity: float = 255.0
    min_range: float = 0.5  # metres: closer returns are the vehicle itself
    height: int = 32  # output panorama
    width: int = 384

    @property
    def elevations(self) -> np.ndarray:
        """Beam elevations in degrees, top beam first (row 0)."""
        return np.linspace(self.fov_up, self.fov_down, self.n_rings)

    @property
    def azimuths(self) -> np.ndarray:
        """Yaw of each full-resolution column, in degrees."""
        return (360.0 * np.arange(self.n_columns) / self.n_columns + 180.0) % 360.0


HDL32E = Sensor()


def to_panorama(points: np.ndarray, sensor: Sensor = HDL32E, rows: np.ndarray | None = None
                ) -> np.ndarray:
    """Project (N, >=4) points to float32 (2, height, width): depth / max range and
    intensity / max intensity, 0 where there is no return.

    Rows come from the beam elevation (bins centred on the beams) unless ``rows`` gives each
    point's laser row. The nearest return wins each pixel; ties go to the earlier point.
    """
    points = np.asarray(points, dtype=np.float32)
    x, y, z, intensity = points[:, 0], points[:, 1], points[:, 2], points[:, 3]
    rng = np.sqrt(x * x + y * y + z * z)
    valid = (rng >= sensor.min_range) & (rng < sensor.max_range)  # False for NaN / inf too

    # Every step is one float32 pass over the points: at 70k points each pass costs ~0.1 ms,
    # so there is no compaction, no gather and no int64 modulo.
    if rows is None:
        rad_per_row = np.float32(np.radians(sensor.fov_up - sensor.fov_down) / (sensor.n_rings - 1))
        with np.errstate(invalid="ignore", divide="ignore"):
            row = np.arcsin(z / rng)
        row -= np.float32(np.radians(sensor.fov_up))
        row *= np.float32(-1.0 / rad_per_row)
        np.rint(row, out=row)
    else:
        row = np.asarray(rows, dtype=np.float32)
    valid &= (row >= 0) & (row < sensor.n_rings)

    # yaw = atan2(x, y) in (-pi, pi]; column 0 looks along yaw = 180 deg. Rounding can give
    # column n_columns (yaw = 180 deg exactly): the grid has one spare column for it, folded
    # into column 0 after the scatter, which saves two passes over the points.
    col = np.arctan2(x, y)
    col *= np.float32(sensor.n_columns / (2 * np.pi))
    col += np.float32(sensor.n_columns / 2)
    np.rint(col, out=col)

    stride = sensor.n_columns + 1
    n_pix = sensor.n_rings * stride
    row *= stride
    row += col
    row[~valid] = n_pix  # invalid points go to a spare slot past the image
    pix = row.astype(np.intp)

    # One scatter-min over a key that packs (range, intensity): the nearest return wins and
    # carries its own intensity, so no index and no gather are needed; equal ranges resolve
    # to the lower intensity whatever the point order, i.e. deterministically.
    # The key is built and read through a (lo, hi) uint32 view: little-endian uint64 halves.
    key = np.empty((len(pix), 2), np.uint32)
    with np.errstate(invalid="ignore"):  # NaN points cast to junk keys in the spare slot
        np.multiply(rng, np.float32(2.0**31 / sensor.max_range), out=key[:, 1], casting="unsafe")
        np.multiply(np.clip(intensity, 0, sensor.max_intensity),
                    np.float32(65535 / sensor.max_intensity), out=key[:, 0], casting="unsafe")
    best = np.full(n_pix + 1, _EMPTY, dtype=np.uint64)
    np.minimum.at(best, pix, key.view(np.uint64).reshape(-1))

    grid = best[:n_pix].reshape(sensor.n_rings, stride)
    np.minimum(grid[:, 0], grid[:, -1], out=grid[:, 0])
    # Decode only the columns that the bilinear resize reads (about a third of them).
    cols, j0, j1, w1 = _column_taps(sensor.n_columns, sensor.width)
    halves = np.take(grid, cols, axis=1)
    halves = halves.view(np.uint32).reshape(sensor.n_rings, len(cols), 2)
    empty = halves[..., 1] == 0xFFFFFFFF
    image = np.empty((2, sensor.n_rings, len(cols)), np.float32)
    np.multiply(halves[..., 1], np.float32(2.0**-31), out=image[0])
    np.multiply(halves[..., 0], np.float32(1.0 / 65535), out=image[1])
    image[:, empty] = 0.0
    image = image[:, :, j0] * (1.0 - w1) + image[:, :, j1] * w1
    if sensor.height != sensor.n_rings:
        image = resize_bilinear(image, sensor.height, sensor.width)
    return image


@lru_cache(maxsize=16)
def _column_taps(n_in: int, n_out: int):
    """Bilinear taps re-indexed onto the sorted set of source columns they touch."""
    i0, i1, w1 = _linear_taps(n_in, n_out)
    cols, inverse = np.unique(np.concatenate([i0, i1]), return_inverse=True)
    return cols, inverse[:n_out], inverse[n_out:], w1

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


def beam_directions(sensor: Sensor = HDL32E) -> np.ndarray:
    """Unit ray directions (n_rings * n_columns, 3) of the full beam grid, row-major."""
    el = np.radians(sensor.elevations)[:, None]
    az = np.radians(sensor.azimuths)[None, :]
    d = np.stack(np.broadcast_arrays(np.cos(el) * np.sin(az), np.cos(el) * np.cos(az),
                                     np.sin(el)), axis=-1)
    return d.reshape(-1, 3).astype(np.float32)
