"""Recordings, read one rotation at a time: a Velodyne ``.pcap`` (``velodyne-decoder``), a ROS 1
``.bag`` or a ROS 2 bag (a folder, ``.db3`` or ``.mcap``; ``rosbags``) of
``sensor_msgs/PointCloud2``, and a KITTI ``sequences/NN/velodyne/`` folder.

A message that cannot be read is skipped and counted, and the count is said at the end; a
recording that holds no point clouds at all is refused with one line naming the file.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..core.errors import ScanError
from .io import _INTENSITY_FIELDS, _RING_FIELDS, Scan, finish_scan, load_scan

log = logging.getLogger(__name__)

RECORDING_SUFFIXES = (".pcap", ".bag", ".db3", ".mcap")
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
# sensor_msgs/PointField datatypes
_DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def is_recording(path: str | Path) -> bool:
    """A file or folder that :func:`read_sequence` reads as one drive."""
    path = Path(path)
    if path.is_file():
        return path.suffix.lower() in RECORDING_SUFFIXES
    return path.is_dir() and ((path / "metadata.yaml").is_file() or _kitti_dir(path) is not None)


def _kitti_dir(path: Path) -> Path | None:
    velodyne = path if path.name == "velodyne" else path / "velodyne"
    if velodyne.is_dir() and any(velodyne.glob("*.bin")):
        return velodyne
    return None


class Recording:
    """The rotations of one recording, each a :class:`~mpo_lightning.data.io.Scan` with its
    ``timestamp``. Iterating reads the file; afterwards ``n_rotations`` (read),
    ``n_yielded`` (kept by ``every_n``), ``n_skipped`` (unreadable messages, with the first
    reason) and ``n_partial`` (incomplete turns at the ends of a pcap) say what happened."""

    def __init__(self, path, topic: str | None = None, every_n: int = 1,
                 intensity_scale: float | str = "auto", n_rings: int = 32):
        self.path = Path(path)
        if not self.path.exists():
            raise ScanError(f"{self.path}: no such file")
        if int(every_n) < 1:
            raise ScanError(f"{self.path}: every_n={every_n} must be >= 1")
        self.topic, self.every_n = topic, int(every_n)
        self.intensity_scale, self.n_rings = intensity_scale, n_rings
        self.n_rotations = self.n_yielded = self.n_skipped = self.n_partial = 0
        self.first_error = ""
        suffix = self.path.suffix.lower()
        if self.path.is_file() and suffix == ".pcap":
            self.kind = "Velodyne pcap"
        elif self.path.is_file() and suffix in (".bag", ".db3", ".mcap") or \
                (self.path / "metadata.yaml").is_file():
            self.kind = "ROS 1 bag" if suffix == ".bag" else "ROS 2 bag"
        elif self.path.is_dir() and _kitti_dir(self.path) is not None:
            self.kind = "KITTI sequence"
        else:
            raise ScanError(f"{self.path}: not a recording (expected a .pcap, a ROS 1 .bag, a ROS 2 "
                            "bag folder / .db3 / .mcap, or a KITTI sequences/NN/velodyne folder)")

    def __iter__(self) -> Iterator[Scan]:
        self.n_rotations = self.n_yielded = self.n_skipped = self.n_partial = 0
        reader = {"Velodyne pcap": self._pcap, "KITTI sequence": self._kitti}.get(self.kind, self._bag)
        for scan in reader():
            self.n_rotations += 1
            if (self.n_rotations - 1) % self.every_n == 0:
                self.n_yielded += 1
                yield scan
        if self.n_skipped:
            log.warning("%s: skipped %d unreadable message(s) of %d (first: %s)", self.path,
                        self.n_skipped, self.n_skipped + self.n_rotations, self.first_error)

    def _skip(self, error: Exception) -> None:
        self.n_skipped += 1
        self.first_error = self.first_error or str(error)

    # -- Velodyne pcap
    def _pcap(self) -> Iterator[Scan]:
        import velodyne_decoder as vd

        from . import hdl32e_pcap

        why = hdl32e_pcap.probe(self.path)
        self.decoder = ("velodyne-decoder decoder" if why
                        else "NumPy HDL-32E decoder, velodyne-decoder's geometry")
        if why:
            log.info("%s: decoded by velodyne-decoder (%s)", self.path, why)
        try:
            packets = vd.read_pcap(str(self.path)) if why else hdl32e_pcap.read_turns(self.path)
            turns = _complete_turns(packets, self)
            yield from (self._velodyne_scan(stamp, pts) for stamp, pts in turns)
        except ScanError:
            raise
        except Exception as exc:
            raise ScanError(f"{self.path}: cannot decode as Velodyne packets "
                            f"({type(exc).__name__}: {exc})") from exc
        if self.n_rotations == 0 and self.n_partial == 0:
            raise ScanError(f"{self.path}: no Velodyne packets (UDP data packets of "
                            f"{vd.PACKET_SIZE} bytes) in this pcap")

    def _velodyne_scan(self, stamp, pts: np.ndarray) -> Scan:
        # velodyne-decoder's columns: x y z intensity time column ring return_type
        columns = pts[:, 5].astype(np.int64)
        scan = Scan(np.ascontiguousarray(pts[:, :4]), ring_ids=pts[:, 6].astype(np.int64),
                    ring="ring", firings=int(columns.max()) + 1 if len(pts) else None, columns=columns,
                    ring_order="lowest",
                    intensity_scale=255.0, intensity_rule="0-255 (Velodyne packets)",
                    timestamp=float(stamp.host), format=f"Velodyne pcap rotation ({self.decoder})",
                    fields=tuple((k, "float32 (decoded)") for k in ("x", "y", "z", "intensity", "ring",
                                                                    "column")))
        return finish_scan(scan, self.path, self.n_rings, self.intensity_scale)

    # -- ROS bags
    def _bag(self) -> Iterator[Scan]:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

        try:
            reader = AnyReader([self.path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
            reader.open()
        except Exception as exc:
            raise ScanError(f"{self.path}: cannot open as a {self.kind} ({type(exc).__name__}: {exc})"
                            ) from exc
        try:
            connections = self._pointcloud_connections(reader)
            for conn, stamp_ns, raw in reader.messages(connections=connections):
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                    scan = pointcloud2_scan(msg, self.path, self.n_rings, self.intensity_scale)
                except ScanError as exc:
                    self._skip(exc)
                    continue
                except Exception as exc:  # a truncated or garbled message
                    self._skip(ScanError(f"message at {stamp_ns} ns: {type(exc).__name__}: {exc}"))
                    continue
                stamp = getattr(getattr(msg, "header", None), "stamp", None)
                scan.timestamp = (stamp.sec + 1e-9 * stamp.nanosec) if stamp is not None and \
                    stamp.sec else stamp_ns * 1e-9
                yield scan
        finally:
            reader.close()

    def _pointcloud_connections(self, reader) -> list:
        topics = {c.topic: c.msgtype for c in reader.connections}
        if self.topic is not None:
            if self.topic not in topics:
                raise ScanError(f"{self.path}: no topic {self.topic!r} (topics: "
                                f"{', '.join(f'{t} [{m}]' for t, m in topics.items()) or 'none'})")
            if topics[self.topic] != POINTCLOUD2:
                raise ScanError(f"{self.path}: topic {self.topic!r} is a {topics[self.topic]}, "
                                f"not a {POINTCLOUD2}")
            chosen = self.topic
        else:
            clouds = [t for t, m in topics.items() if m == POINTCLOUD2]
            if not clouds:
                raise ScanError(f"{self.path}: no {POINTCLOUD2} topic (topics: "
                                f"{', '.join(f'{t} [{m}]' for t, m in topics.items()) or 'none'})")
            if len(clouds) > 1:
                raise ScanError(f"{self.path}: {len(clouds)} point-cloud topics ({', '.join(clouds)}): "
                                "choose one with topic=")
            chosen = clouds[0]
        self.topic = chosen
        return [c for c in reader.connections if c.topic == chosen]

    # -- KITTI sequences/NN/velodyne
    def _kitti(self) -> Iterator[Scan]:
        folder = _kitti_dir(self.path)
        files = sorted(folder.glob("*.bin"))
        times_file = folder.parent / "times.txt"
        times = np.loadtxt(times_file, ndmin=1) if times_file.is_file() else None
        if times is not None and len(times) != len(files):
            log.warning("%s: %d times for %d scans: timestamps ignored", times_file, len(times), len(files))
            times = None
        for i, f in enumerate(files):
            try:
                scan = load_scan(f, n_rings=self.n_rings, intensity_scale=self.intensity_scale)
            except ScanError as exc:
                self._skip(exc)
                continue
            scan.timestamp = float(times[i]) if times is not None else None
            yield scan


def _complete_turns(turns, recording: Recording):
    """Whole rotations only: a capture starts and ends mid-turn, and a turn with under 90 %
    of the firings of the fullest turn so far (or of the next one) is dropped and counted."""
    fullest, pending = 0, None
    for stamp, pts in turns:
        firings = int(pts[:, 5].max()) + 1 if len(pts) else 0
        fullest = max(fullest, firings)
        if pending is not None:
            if pending[2] >= 0.9 * fullest:
                yield pending[:2]
            else:
                recording.n_partial += 1
        pending = (stamp, pts, firings)
    if pending is not None:
        if pending[2] >= 0.9 * fullest:
            yield pending[:2]
        else:
            recording.n_partial += 1


def pointcloud2_scan(msg, path, n_rings: int = 32, intensity_scale: float | str = "auto") -> Scan:
    """A ``sensor_msgs/PointCloud2`` as a Scan: fields by name and datatype from the message,
    not by position; rows from its ring field, or from the grid row of an organised cloud."""
    fields = {f.name: f for f in msg.fields}
    if not {"x", "y", "z"} <= set(fields):
        raise ScanError(f"{path}: PointCloud2 without x/y/z fields (fields: {', '.join(fields)})")
    unknown = [f.name for f in msg.fields if f.datatype not in _DATATYPES]
    if unknown:
        raise ScanError(f"{path}: PointCloud2 field {unknown[0]!r} has unknown datatype")
    order = ">" if msg.is_bigendian else "<"
    dtype = np.dtype({"names": list(fields), "offsets": [f.offset for f in fields.values()],
                      "formats": [order + _DATATYPES[f.datatype] for f in fields.values()],
                      "itemsize": msg.point_step})
    height, width = int(msg.height), int(msg.width)
    data = np.asarray(msg.data, np.uint8)
    if len(data) < height * msg.row_step or msg.row_step < width * msg.point_step:
        raise ScanError(f"{path}: PointCloud2 holds {len(data)} bytes, its header says "
                        f"{height} x {msg.row_step}")
    if height > 1 and msg.row_step != width * msg.point_step:  # padded rows
        data = np.ascontiguousarray(data[:height * msg.row_step].reshape(height, msg.row_step)
                                    [:, :width * msg.point_step])
    cloud = np.frombuffer(data, dtype=dtype, count=height * width)
    intensity = next((k for k in _INTENSITY_FIELDS if k in fields), None)
    ring = next((k for k in _RING_FIELDS if k in fields), None)
    points = np.empty((len(cloud), 4), np.float32)
    for i, k in enumerate(("x", "y", "z")):
        points[:, i] = cloud[k]
    points[:, 3] = cloud[intensity] if intensity else 0.0
    scan = Scan(points, has_intensity=intensity is not None,
                fields=tuple((k, str(np.dtype(_DATATYPES[f.datatype]))) for k, f in fields.items()),
                format=f"PointCloud2 {'organised' if height > 1 else 'unorganised'} (intensity: "
                       f"{intensity or 'none'}, ring: {ring or ('grid row' if height > 1 else 'none')})")
    if ring is not None:
        scan.ring_ids, scan.ring = cloud[ring].astype(np.int64), ring
    elif height > 1:  # an organised cloud (Ouster): the grid row is the beam, top first
        if height > n_rings:
            raise ScanError(f"{path}: an organised PointCloud2 of {height} rows does not fit a "
                            f"{n_rings}-ring sensor (choose the sensor preset, e.g. sensor=os1-64)")
        scan.rows, scan.ring = np.repeat(np.arange(height), width), "grid row (row 0 = top beam)"
    if height > 1:
        scan.firings, scan.columns = width, np.tile(np.arange(width), height)
    return finish_scan(scan, path, n_rings, intensity_scale)


def read_sequence(path: str | Path, topic: str | None = None, every_n: int = 1,
                  intensity_scale: float | str = "auto", n_rings: int = 32) -> Recording:
    """The rotations of a recording, every ``every_n``-th one, each a Scan with its
    ``timestamp`` (seconds). ``topic``: the PointCloud2 topic of a bag, found by itself when
    the bag has one."""
    return Recording(path, topic, every_n, intensity_scale, n_rings)


# the Velodyne ROS driver's PointXYZIRT layout: x y z intensity (float32), ring (uint16), time
_VELODYNE_FIELDS = (("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7), ("ring", 16, 4),
                    ("time", 18, 7))


def write_bag(path: str | Path, scans, topic: str = "/velodyne_points", frame_id: str = "velodyne",
              storage: str = "sqlite3") -> Path:
    """Write scans (each a Scan with ring ids, or (points, ring) arrays) as PointCloud2 messages
    with the Velodyne driver's fields: a ROS 1 bag where ``path`` ends in ``.bag``, else a ROS 2
    bag folder (``storage``: sqlite3 or mcap). Timestamps are the scans' own, or 10 Hz."""
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    ros1 = path.suffix == ".bag"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    types = {n: store.types[f"{p}/msg/{n}"] for p, n in (("sensor_msgs", "PointCloud2"),
                                                       ("sensor_msgs", "PointField"),
                                                       ("std_msgs", "Header"),
                                                       ("builtin_interfaces", "Time"))}
    fields = [types["PointField"](name=n, offset=o, datatype=d, count=1) for n, o, d in _VELODYNE_FIELDS]
    layout = np.dtype({"names": [f[0] for f in _VELODYNE_FIELDS], "offsets": [f[1] for f in _VELODYNE_FIELDS],
                       "formats": ["<f4", "<f4", "<f4", "<f4", "<u2", "<f4"], "itemsize": 22})
    if ros1:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        writer = Writer(path, version=9, storage_plugin=StoragePlugin[storage.upper()])
    with writer:
        conn = writer.add_connection(topic, POINTCLOUD2, typestore=store)
        for i, scan in enumerate(scans):
            points, ring = (scan.points, scan.ring_ids) if isinstance(scan, Scan) else scan
            stamp = scan.timestamp if isinstance(scan, Scan) and scan.timestamp else 1e9 + 0.1 * i
            cloud = np.zeros(len(points), layout)
            for k, col in zip("xyz", points[:, :3].T):
                cloud[k] = col
            cloud["intensity"], cloud["ring"] = points[:, 3], ring
            sec, nsec = int(stamp), int(round((stamp % 1) * 1e9)) % 1_000_000_000
            time = types["Time"](sec=sec, nanosec=nsec)
            header = (types["Header"](seq=i, stamp=time, frame_id=frame_id) if ros1
                      else types["Header"](stamp=time, frame_id=frame_id))
            msg = types["PointCloud2"](header=header, height=1, width=len(points), fields=fields,
                                       is_bigendian=False, point_step=22, row_step=22 * len(points),
                                       data=cloud.view(np.uint8).reshape(-1), is_dense=True)
            raw = store.serialize_ros1(msg, POINTCLOUD2) if ros1 else store.serialize_cdr(msg, POINTCLOUD2)
            writer.write(conn, sec * 1_000_000_000 + nsec, raw)
    return path
