"""A scan file read once, projected for whichever model classifies it: :func:`read_scan`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..core.errors import ConfigError
from ..data.inputs import is_point_array, model_input, read_as_panorama, scan_panorama
from ..data.io import PANORAMA_SUFFIXES, Scan, load_scan
from ..data.projection import Sensor
from ..data.recordings import is_recording
from ..data.sensors import make_sensor


@dataclass
class LidarScan:
    """One scan: its file, the sensor it is projected with (None: the model's own) and, for a
    point cloud, its points as read (``cloud.points``: x, y, z in metres and intensity on the
    0-255 scale; ``cloud.describe()``: what the reader assumed). A stored panorama has no
    cloud."""
    path: Path
    sensor: Sensor | None
    cloud: Scan | None
    intensity_scale: float | str = "auto"
    _read_rings: int = field(default=32, repr=False)

    @property
    def points(self) -> np.ndarray | None:
        return None if self.cloud is None else self.cloud.points

    def input_for(self, hp: dict) -> torch.Tensor:
        """The model input (C, H, W) of a model with hyper-parameters ``hp``, projected exactly
        as ``predict`` projects this file: on this scan's sensor, or the model's where it has
        none, and the model's intensity scale (the file is read again where it needs another
        scale or ring count than it was read with)."""
        sensor = self.sensor or make_sensor(hp.get("input_sensor"))
        scale = hp.get("input_intensity_scale", "auto")
        if self.cloud is None:
            pano, has_reflectance, _, _ = read_as_panorama(self.path, sensor, scale)
            return model_input(pano, has_reflectance, hp, self.path)
        cloud = self.cloud
        if (scale, sensor.n_rings) != (self.intensity_scale, self._read_rings):
            cloud = load_scan(self.path, n_rings=sensor.n_rings, intensity_scale=scale)
        return model_input(scan_panorama(cloud, sensor, self.path), cloud.has_intensity, hp, self.path)


def read_scan(path: str | Path, sensor: str | Sensor | dict | None = None,
              intensity_scale: float | str = "auto") -> LidarScan:
    """A scan or panorama file, in any format ``predict`` reads (``data.io.SCAN_SUFFIXES``:
    KITTI ``.bin``, nuScenes ``.pcd.bin``, ``.pcd``, ``.ply`` ...; stored panoramas ``.npy`` /
    ``.npz``), read now: a file it cannot read is refused with one line naming it.
    ``sensor``: a preset name (``hdl32e``, ``hdl64e``, ``vlp16``, ``vlp32c``, ``os1-32`` ...)
    or a :class:`Sensor`; None projects it on the model's own sensor.
    Recordings (pcap, bags) hold many scans: give them to ``Model.predict_many``."""
    path = Path(path)
    if is_recording(path):
        raise ConfigError(f"{path}: a recording of many rotations; classify it with "
                          "model.predict_many(path)")
    chosen = make_sensor(sensor) if sensor is not None else None
    rings = (chosen or make_sensor(None)).n_rings
    stored_panorama = path.suffix.lower() in PANORAMA_SUFFIXES and not is_point_array(path)
    if stored_panorama:
        read_as_panorama(path, chosen or make_sensor(None), intensity_scale)  # refused now if unreadable
        return LidarScan(path, chosen, None, intensity_scale, rings)
    return LidarScan(path, chosen, load_scan(path, n_rings=rings, intensity_scale=intensity_scale),
                     intensity_scale, rings)
