"""Readers: point clouds (.pcd .ply .bin .npy) and preprocessed panoramas (.npy .npz)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import ConfigError, ScanError

log = logging.getLogger(__name__)

SCAN_SUFFIXES = (".pcd", ".ply", ".bin", ".npy")
PANORAMA_SUFFIXES = (".npy", ".npz")
_INTENSITY_FIELDS = ("intensity", "intensities", "reflectance", "remission", "scalar_intensity",
                     "reflectivity", "i")
_RING_FIELDS = ("ring", "laser_id", "channel")  # laser index, 0 = the lowest beam


@dataclass
class Scan:
    """A point cloud and what its reader assumed about it.

    ``points`` (N, 4) x, y, z in metres and intensity on the Velodyne 0-255 scale whatever the
    file stores; ``rows`` the laser row of each point (0 = top beam) where the file carries a
    ring id, else None; ``n_dropped`` NaN / inf points removed; ``n_no_returns`` points at
    exactly (0, 0, 0), a driver's placeholder for a missing return, removed; ``format`` what
    the file was read as; ``fields`` its fields and their dtypes; ``intensity_scale`` the full
    scale the file's intensity was read on, and ``intensity_rule`` why; ``ring`` how rows were
    found; ``firings`` the firings per turn where the file says so (a 20 Hz recording has half
    the columns of a 10 Hz one); ``timestamp`` seconds, for a rotation of a recording.
    """

    points: np.ndarray
    rows: np.ndarray | None = None
    has_intensity: bool = True
    n_dropped: int = 0
    n_no_returns: int = 0
    format: str = ""
    firings: int | None = None
    fields: tuple = ()
    intensity_scale: float | None = None
    intensity_rule: str = ""
    ring: str = "none"
    timestamp: float | None = None
    ring_ids: np.ndarray | None = None  # as stored; ``rows`` are derived from them
    columns: np.ndarray | None = None  # each point's firing (0 .. firings - 1), where known
    ring_order: str | None = None  # "lowest": ring 0 is the lowest beam by format; None: from the data

    def describe(self) -> str:
        """One line: what was read and assumed."""
        return (f"{self.format}; {len(self.points)} points (dropped: {self.n_no_returns} no-returns "
                f"at (0, 0, 0), {self.n_dropped} NaN/inf); intensity: {self.intensity_rule or 'none'}; "
                f"rows: {self.ring}")


def read_scan(path: str | Path, require_intensity: bool = False,
              intensity_scale: float | str = "auto") -> np.ndarray:
    """Read a scan as float32 (N, 4): x, y, z in metres and intensity on the 0-255 scale."""
    return load_scan(path, require_intensity=require_intensity, intensity_scale=intensity_scale).points


def load_scan(path: str | Path, require_intensity: bool = False, n_rings: int = 32,
              intensity_scale: float | str = "auto") -> Scan:
    """Like :func:`read_scan`, keeping the rows, the counts of dropped points and what the
    reader assumed. ``intensity_scale``: the full scale of the file's intensity where its
    format does not fix one (``auto``: decided from the data, e.g. [0, 1] when no value
    exceeds 1); ``n_rings``: the sensor's, to check ring ids against."""
    path = Path(path)
    if not path.is_file():
        raise ScanError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise ScanError(f"{path}: empty file")
    suffix = path.suffix.lower()
    try:
        if suffix in (".pcd", ".ply"):
            scan = _read_open3d(path)
        elif path.name.lower().endswith(".pcd.bin"):
            scan = _read_nuscenes(path, n_rings)
        elif suffix == ".bin":
            scan = _read_bin(path)
        elif suffix == ".npy":
            scan = _read_npy(path)
        else:
            raise ScanError(
                f"{path}: unknown scan suffix {suffix!r} (expected one of {', '.join(SCAN_SUFFIXES)}; "
                "recordings (.pcap, .bag, .db3, .mcap) are read with read_sequence)"
            )
    except ScanError:
        raise
    except Exception as exc:  # any reader failure on garbage bytes becomes one clear error
        raise ScanError(f"{path}: cannot read scan ({type(exc).__name__}: {exc})") from exc
    return finish_scan(scan, path, n_rings, intensity_scale, require_intensity)


def finish_scan(scan: Scan, path, n_rings: int = 32, intensity_scale: float | str = "auto",
                require_intensity: bool = False) -> Scan:
    """What every reader shares: NaN / inf and (0, 0, 0) points dropped, ring ids checked and
    turned into rows, intensity brought to 0-255."""
    if require_intensity and not scan.has_intensity:
        raise ScanError(f"{path}: no intensity field, but the reflectance modality needs one")
    if not np.isfinite(scan.points).all():  # one pass over the common case
        finite = np.isfinite(scan.points).all(axis=1)
        scan.n_dropped = int((~finite).sum())
        _keep(scan, finite)
    on_axis = np.flatnonzero(scan.points[:, 0] == 0)  # (0, 0, 0) candidates, few
    placeholder = on_axis[~np.any(scan.points[on_axis, 1:3] != 0, axis=1)]
    if placeholder.size:
        scan.n_no_returns = int(placeholder.size)
        keep = np.ones(len(scan.points), bool)
        keep[placeholder] = False
        _keep(scan, keep)
    if scan.ring_ids is not None:
        scan.rows, scan.ring = _rows_from_ring(scan.ring_ids, scan.points, n_rings, path, scan.ring,
                                               scan.ring_order)
    _scale_intensity(scan, path, intensity_scale)
    return scan


def _keep(scan: Scan, mask: np.ndarray) -> None:
    scan.points = scan.points[mask]
    scan.rows = None if scan.rows is None else scan.rows[mask]
    scan.ring_ids = None if scan.ring_ids is None else scan.ring_ids[mask]
    scan.columns = None if scan.columns is None else scan.columns[mask]


def _rows_from_ring(ring: np.ndarray, points: np.ndarray, n_rings: int, path, field: str,
                    order: str | None = None):
    """Rows (0 = top beam) from ring ids. Velodyne drivers count rings from the lowest beam
    up, Ouster's from the top down: where the format does not say (``order``), the order is
    read from the data (the mean elevation of the first and last ring present), and said."""
    if ring.size == 0:
        return ring.astype(np.int64), f"ring ({field})"
    if not np.issubdtype(ring.dtype, np.integer):
        if not np.isfinite(ring).all() or (ring % 1).any():
            raise ScanError(f"{path}: ring field {field!r} holds non-integer values")
    ring = ring.astype(np.int64)
    lo, hi = int(ring.min()), int(ring.max())
    if lo < 0 or hi >= n_rings:
        raise ScanError(f"{path}: ring ids {lo}..{hi} do not fit a {n_rings}-ring sensor "
                        "(choose the sensor preset, e.g. sensor=hdl64e, or sensor.rows=elevation)")
    if order == "lowest":
        return (n_rings - 1) - ring, f"ring ({field}: ring 0 = the lowest beam, by format)"
    if lo == hi:
        return (n_rings - 1) - ring, f"ring ({field}, one ring only: taken as Velodyne order)"

    def sine_of_elevation(r: int) -> float:
        p = points[ring == r, :3]
        return float((p[:, 2] / np.maximum(np.linalg.norm(p, axis=1), 1e-6)).mean())

    up = sine_of_elevation(lo) < sine_of_elevation(hi)
    if up:
        return (n_rings - 1) - ring, f"ring ({field}: ring 0 = the lowest beam, read from the data)"
    return ring, f"ring ({field}: ring 0 = the top beam, read from the data)"


def auto_intensity_scale(intensity: np.ndarray) -> tuple[float, str]:
    """The full scale of an intensity channel that no format fixes, decided from its values."""
    finite = intensity[np.isfinite(intensity)]
    top = float(finite.max()) if finite.size else 0.0
    if top <= 0:
        return 255.0, "auto: all zero"
    if top <= 1.0 and (finite % 1).any():
        return 1.0, "auto: [0, 1] (no value above 1), scaled to 0-255"
    if top <= 255.0:
        return 255.0, "auto: 0-255"
    if top <= 65535.0:
        return 65535.0, "auto: 16-bit 0-65535 (values above 255), scaled to 0-255"
    return top, "auto: the largest value taken as full scale, scaled to 0-255"


def check_intensity_scale(value) -> float | str:
    """``auto``, or the positive full scale of a file's intensity (the data.intensity_scale key)."""
    if value in (None, "auto"):
        return "auto"
    try:
        scale = float(value)
    except (TypeError, ValueError):
        scale = -1.0
    if scale <= 0:
        raise ConfigError(f"data.intensity_scale={value!r}: 'auto' or the files' full-scale "
                          "intensity, positive (1 for [0, 1], 255, 65535)")
    return scale


def _scale_intensity(scan: Scan, path, intensity_scale) -> None:
    if not scan.has_intensity:
        scan.intensity_scale, scan.intensity_rule = None, "none (no intensity field)"
        return
    if scan.intensity_scale is not None:  # fixed by the format
        scale = scan.intensity_scale
    elif intensity_scale in (None, "auto"):
        scale, scan.intensity_rule = auto_intensity_scale(scan.points[:, 3])
    else:
        scale = check_intensity_scale(intensity_scale)
        scan.intensity_rule = f"data.intensity_scale={scale:g}"
    scan.intensity_scale = scale
    if scale != 255.0:
        scan.points[:, 3] *= np.float32(255.0 / scale)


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


_PCD_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("U", 1): "u1", ("U", 2): "<u2", ("U", 4): "<u4",
              ("U", 8): "<u8", ("I", 1): "i1", ("I", 2): "<i2", ("I", 4): "<i4", ("I", 8): "<i8"}


def _read_pcd_binary(path: Path) -> Scan | None:
    """A ``DATA binary`` PCD read with NumPy (one structured view of the file, ~10x faster
    than Open3D's reader); None for ASCII and compressed PCDs, which Open3D reads."""
    header: dict[str, list[str]] = {}
    with open(path, "rb") as f:
        for _ in range(32):
            line = f.readline()
            if not line:
                return None
            words = line.decode("ascii", "replace").split()
            if not words or words[0].startswith("#"):
                continue
            header[words[0].upper()] = words[1:]
            if words[0].upper() == "DATA":
                break
        offset = f.tell()
    if header.get("DATA") != ["binary"] or "POINTS" not in header:
        return None
    names = header.get("FIELDS", [])
    sizes, types = header.get("SIZE", []), header.get("TYPE", [])
    counts = header.get("COUNT", ["1"] * len(names))
    if not (len(names) == len(sizes) == len(types) == len(counts)) or not {"x", "y", "z"} <= set(names):
        return None  # an odd header: Open3D decides
    try:
        formats = [(_PCD_TYPES[(t, int(n))], int(c)) for t, n, c in zip(types, sizes, counts)]
    except (KeyError, ValueError):
        return None
    dtype = np.dtype([(f"{name}{i}" if name == "_" else name, fmt, (c,) if c > 1 else ())
                      for i, (name, (fmt, c)) in enumerate(zip(names, formats))])
    n = int(header["POINTS"][0])
    data = np.fromfile(path, dtype=np.uint8, offset=offset)
    if len(data) < n * dtype.itemsize:
        raise ScanError(f"{path}: truncated: header says {n} points, read {len(data) // dtype.itemsize}")
    table = data[: n * dtype.itemsize].view(dtype)
    if n == 0:
        raise ScanError(f"{path}: no points could be read (no x/y/z, truncated or garbled file?)")
    points = np.empty((n, 4), np.float32)  # each field copied (and cast) once, in place
    for i, k in enumerate("xyz"):
        points[:, i] = table[k]
    fields = tuple((k, np.dtype(dtype[k].base).name) for k in dtype.names if not k.startswith("_"))
    field = next((k for k in _INTENSITY_FIELDS if k in dtype.names), None)
    points[:, 3] = table[field].reshape(n, -1)[:, 0] if field is not None else 0.0
    ring_field = next((k for k in _RING_FIELDS if k in dtype.names), None)
    ring = None if ring_field is None else table[ring_field].reshape(-1).copy()
    return Scan(points, has_intensity=field is not None, fields=fields, ring=ring_field or "none",
                ring_ids=ring, format=f"PCD (intensity: {field or 'none'}, ring: {ring_field or 'none'})")


def _read_open3d(path: Path) -> Scan:
    import open3d as o3d

    if path.suffix.lower() == ".pcd":
        fast = _read_pcd_binary(path)
        if fast is not None:
            return fast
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
        raise ScanError(f"{path}: no points could be read (no x/y/z, truncated or garbled file?)")
    xyz = pcd.point["positions"].numpy().astype(np.float32, copy=False).reshape(-1, 3)
    if expected is not None and len(xyz) != expected:
        raise ScanError(f"{path}: truncated: header says {expected} points, read {len(xyz)}")
    fields = tuple((n, str(pcd.point[k].dtype).lower()) for k in pcd.point
                   for n in (("x", "y", "z") if k == "positions" else (k,)))
    field = next((k for k in _INTENSITY_FIELDS if k in pcd.point), None)
    if field is not None:
        intensity = pcd.point[field].numpy().astype(np.float32).reshape(len(xyz), -1)[:, 0]
    else:
        intensity = np.zeros(len(xyz), np.float32)
    ring_field = next((k for k in _RING_FIELDS if k in pcd.point), None)
    ring = None if ring_field is None else pcd.point[ring_field].numpy().reshape(-1)
    points = np.column_stack([xyz, intensity]).astype(np.float32, copy=False)
    return Scan(points, has_intensity=field is not None, fields=fields, ring=ring_field or "none",
                ring_ids=ring, format=f"{path.suffix.lower()[1:].upper()} (intensity: "
                                      f"{field or 'none'}, ring: {ring_field or 'none'})")


def _read_nuscenes(path: Path, n_rings: int) -> Scan:
    """nuScenes ``LIDAR_TOP`` ``.pcd.bin``: float32 N x 5 (x, y, z, intensity 0-255, ring with
    0 = the lowest laser), the HDL-32E's ring id kept as each point's row."""
    size = path.stat().st_size
    if size % 20:
        raise ScanError(f"{path}: {size} bytes is not a multiple of 20 (nuScenes .pcd.bin: float32 "
                        "x y z intensity ring)")
    data = np.fromfile(path, dtype="<f4").reshape(-1, 5)
    ring = data[:, 4]
    # stored firing by firing, rings 0..31 in each: the point's index gives its firing
    by_firing = len(ring) % n_rings == 0 and bool(
        (ring.reshape(-1, n_rings) == np.arange(n_rings, dtype=np.float32)).all())
    if not by_firing and (not np.isfinite(ring).all() or ring.min() < 0 or ring.max() >= n_rings
                          or (ring % 1).any()):
        raise ScanError(f"{path}: its 5th column is not a ring id in 0..{n_rings - 1} "
                        "(not a nuScenes .pcd.bin of a 32-beam sensor)")
    ring = ring.astype(np.int64)
    firings = len(ring) // n_rings if by_firing else None
    columns = np.arange(len(ring)) // n_rings if by_firing else None
    return Scan(np.ascontiguousarray(data[:, :4]), ring_ids=ring, firings=firings, ring="ring",
                columns=columns, ring_order="lowest",
                fields=(("x", "float32"), ("y", "float32"), ("z", "float32"),
                        ("intensity", "float32"), ("ring", "float32")),
                intensity_scale=255.0, intensity_rule="0-255 (nuScenes format)",
                format="nuScenes .pcd.bin (HDL-32E; " + (f"{firings} firings per turn, stored by firing)"
                                                          if firings else "not stored by firing)"))


def _read_bin(path: Path) -> Scan:
    size = path.stat().st_size
    if size % 16:
        raise ScanError(f"{path}: {size} bytes is not a multiple of 16 (float32 x y z intensity)")
    points = np.fromfile(path, dtype="<f4").reshape(-1, 4).copy()
    # KITTI stores reflectance in [0, 1], other exports of this layout 0-255: the auto scale
    # tells them apart (a Velodyne scan on 0-255 has returns far above 1).
    return Scan(points, format="KITTI .bin (float32 x y z reflectance; no ring)",
                fields=tuple((k, "float32") for k in ("x", "y", "z", "reflectance")))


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
    organised = rows is not None
    columns = np.tile(np.arange(array.shape[1]), array.shape[0]) if organised else None
    names = ("x", "y", "z", "intensity")[:min(4, array.shape[-1])]
    return Scan(points[:, :4].astype(np.float32), rows=rows, has_intensity=has_intensity,
                firings=array.shape[1] if organised else None, columns=columns,
                ring="grid row (row 0 = top beam)" if organised else "none",
                fields=tuple((k, str(array.dtype)) for k in names),
                format=f".npy {'organised H x W' if organised else 'N'} x {array.shape[-1]} {array.dtype}")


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
