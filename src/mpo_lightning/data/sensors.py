"""Spinning LiDARs: the geometry a scan is projected with, and presets of common sensors.

Nominal figures from the manufacturers' manuals. The model input stays 32 x 384 whatever the
sensor: its rings are resampled to 32 rows over the sensor's own field of view.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from ..core.errors import ConfigError

ROW_MODES = ("auto", "ring", "elevation")


@dataclass(frozen=True)
class Sensor:
    """Geometry of a spinning multi-beam LiDAR (defaults: Velodyne HDL-32E) and the output size.

    Azimuth follows the real Sparse MPO panoramas: column ``j`` looks along
    ``yaw = 360 * j / n_columns + 180`` degrees with ``yaw = atan2(x, y)``. ``beams`` lists the
    beam elevations (top first) of sensors whose beams are not evenly spaced; ``rows`` says
    where a point's row comes from: its ring id (``ring``), its elevation (``elevation``), or
    the ring where the scan has one (``auto``).
    """

    n_rings: int = 32
    fov_up: float = 10.67  # degrees, elevation of the top beam
    fov_down: float = -30.67  # degrees, elevation of the bottom beam
    n_columns: int = 2166  # firings per turn
    max_range: float = 100.0  # metres
    max_intensity: float = 255.0
    min_range: float = 0.5  # metres: closer returns are the vehicle itself
    height: int = 32  # output panorama
    width: int = 384
    beams: tuple[float, ...] | None = None
    rows: str = "auto"
    name: str = "hdl32e"

    def __post_init__(self):
        if self.rows not in ROW_MODES:
            raise ConfigError(f"sensor.rows={self.rows!r}: choose one of {', '.join(ROW_MODES)}")
        if self.beams is not None:
            beams = tuple(float(b) for b in self.beams)
            if len(beams) != self.n_rings or any(a <= b for a, b in zip(beams, beams[1:])):
                raise ConfigError(f"sensor.beams: {self.n_rings} elevations, top first, strictly "
                                  f"decreasing (got {len(beams)})")
            object.__setattr__(self, "beams", beams)
            object.__setattr__(self, "fov_up", beams[0])
            object.__setattr__(self, "fov_down", beams[-1])

    @property
    def elevations(self) -> np.ndarray:
        """Beam elevations in degrees, top beam first (row 0)."""
        if self.beams is not None:
            return np.asarray(self.beams, np.float64)
        return np.linspace(self.fov_up, self.fov_down, self.n_rings)

    @property
    def azimuths(self) -> np.ndarray:
        """Yaw of each full-resolution column, in degrees."""
        return (360.0 * np.arange(self.n_columns) / self.n_columns + 180.0) % 360.0

    @property
    def grid_rows(self) -> int:
        """Rows of the full-resolution grid: one per ring, or the output's rows where the
        sensor has more rings than that (several rings share a row, the nearest return wins)."""
        return min(self.n_rings, self.height)


def _hdl64e_beams() -> tuple[float, ...]:
    # HDL-64E S2 (KITTI): upper block +2.0 to -8.33 deg in 1/3 deg steps, lower block -8.83
    # to -24.33 deg in 1/2 deg steps.
    return tuple(np.round(np.r_[np.linspace(2.0, -8.33, 32), np.linspace(-8.83, -24.33, 32)], 3))


_VLP32C_BEAMS = (15.0, 10.333, 7.0, 4.667, 3.333, 2.333, 1.667, 1.333, 1.0, 0.667, 0.333, 0.0,
                 -0.333, -0.667, -1.0, -1.333, -1.667, -2.0, -2.333, -2.667, -3.0, -3.333, -3.667,
                 -4.0, -4.667, -5.333, -6.148, -7.254, -8.843, -11.31, -15.639, -25.0)

SENSORS: dict[str, Sensor] = {
    "hdl32e": Sensor(),
    "hdl64e": Sensor(n_rings=64, n_columns=2083, max_range=120.0, beams=_hdl64e_beams(),
                     name="hdl64e"),
    "vlp16": Sensor(n_rings=16, fov_up=15.0, fov_down=-15.0, n_columns=1800, name="vlp16"),
    "vlp32c": Sensor(n_rings=32, n_columns=1800, max_range=200.0, beams=_VLP32C_BEAMS,
                     name="vlp32c"),
    # Ouster OS1 (rev 6/7): 45 deg vertical field of view, evenly spaced, 1024 columns at 10 Hz.
    "os1-32": Sensor(n_rings=32, fov_up=22.5, fov_down=-22.5, n_columns=1024, max_range=120.0,
                     name="os1-32"),
    "os1-64": Sensor(n_rings=64, fov_up=22.5, fov_down=-22.5, n_columns=1024, max_range=120.0,
                     name="os1-64"),
    "os1-128": Sensor(n_rings=128, fov_up=22.5, fov_down=-22.5, n_columns=1024, max_range=120.0,
                      name="os1-128"),
}
HDL32E = SENSORS["hdl32e"]


def make_sensor(spec=None) -> Sensor:
    """A :class:`Sensor` from a preset name, a :class:`Sensor`, or a mapping (config
    ``sensor:``) of ``preset`` plus overrides; keys left null keep the preset's value."""
    if spec is None:
        return HDL32E
    if isinstance(spec, Sensor):
        return spec
    if isinstance(spec, str):
        spec = {"preset": spec}
    spec = {k: v for k, v in dict(spec).items() if v is not None}
    name = spec.pop("preset", None) or spec.get("name") or "hdl32e"
    if name not in SENSORS:
        raise ConfigError(f"sensor={name!r}: no such preset (choose one of {', '.join(SENSORS)})")
    known = {f.name for f in fields(Sensor)}
    unknown = sorted(set(spec) - known)
    if unknown:
        raise ConfigError(f"sensor.{unknown[0]}: no such sensor key (keys: {', '.join(sorted(known))})")
    if "beams" in spec:
        spec["beams"] = tuple(spec["beams"])
    spec.setdefault("name", name)
    return replace(SENSORS[name], **spec)
