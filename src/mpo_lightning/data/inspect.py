"""What a scan file or a recording was read as, its panorama's empty pixels and isolated holes,
and its picture (the command: ``python -m mpo_lightning.inspect``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.errors import ScanError
from .inputs import assumptions, is_point_array, projection_sensor, scan_panorama
from .io import PANORAMA_SUFFIXES, Scan, load_scan, read_panorama
from .recordings import is_recording, read_sequence
from .sensors import Sensor


def isolated_holes(depth: np.ndarray) -> np.ndarray:
    """Empty pixels whose neighbours left, right (around the azimuth) and above and below
    (where the image has them) all hold returns: holes the scene did not make. ``depth``:
    (..., H, W)."""
    full = depth > 0
    isolated = ~full & np.roll(full, 1, axis=-1) & np.roll(full, -1, axis=-1)
    isolated[..., 1:, :] &= full[..., :-1, :]
    isolated[..., :-1, :] &= full[..., 1:, :]
    return isolated


def hole_figures(depth: np.ndarray) -> dict:
    return {"empty": float((depth <= 0).mean()), "isolated_holes": float(isolated_holes(depth).mean())}


def describe_scan(scan: Scan, sensor: Sensor, path) -> tuple[dict, np.ndarray]:
    """What was read and assumed, and the panorama, as the framework projects the scan."""
    pano = scan_panorama(scan, sensor, path)
    grid_sensor = projection_sensor(scan, sensor, path)
    grid = scan_panorama(scan, sensor, path, full_grid=True)
    returns = pano[0] > 0
    info = {
        "read as": scan.format,
        "fields": ", ".join(f"{n} {t}" for n, t in scan.fields) or "-",
        "points": f"{len(scan.points)} kept; dropped {scan.n_no_returns} no-returns at (0, 0, 0) "
                  f"and {scan.n_dropped} NaN/inf",
        "intensity": _intensity_text(scan),
        "ring": "present" if scan.rows is not None else "absent",
        "assumed": assumptions(scan, sensor),
        "sensor": f"{sensor.name} ({sensor.n_rings} rings, {sensor.fov_up:+.2f} to "
                  f"{sensor.fov_down:+.2f} deg, max range {sensor.max_range:g} m)",
        "grid": f"{grid_sensor.grid_rows} x {grid_sensor.n_columns} ("
                + ("the scan's own firings" if grid_sensor.n_columns != sensor.n_columns
                   else "sensor.n_columns") + ")",
        "panorama": _holes_text(hole_figures(pano[0]), pano.shape[1:]),
        "full grid": _holes_text(hole_figures(grid[0]), grid.shape[1:]),
        "reflectance over returns": (f"median {np.median(pano[1][returns]):.3f}, 90th percentile "
                                     f"{np.percentile(pano[1][returns], 90):.3f}") if returns.any() else "-",
    }
    return info, pano


def _intensity_text(scan: Scan) -> str:
    if not (scan.has_intensity and len(scan.points)):
        return scan.intensity_rule or "none"
    largest = scan.intensity_scale * float(scan.points[:, 3].max()) / 255  # as the file stores it
    return f"{scan.intensity_rule} (the file's largest value: {largest:.4g})"


def _holes_text(figures: dict, shape) -> str:
    return (f"{shape[0]} x {shape[1]}: {100 * figures['empty']:.1f} % empty, "
            f"{100 * figures['isolated_holes']:.2f} % isolated holes")


def inspect(path: Path, sensor: Sensor, topic: str | None = None, intensity_scale="auto",
            index: int = 0) -> tuple[dict, np.ndarray]:
    """The report lines of ``path`` and the panorama it draws (a recording: its
    ``index``-th rotation)."""
    if is_recording(path):
        recording = read_sequence(path, topic, 1, intensity_scale, sensor.n_rings)
        chosen, stamps, points = None, [], []
        for i, scan in enumerate(recording):
            stamps.append(scan.timestamp)
            points.append(len(scan.points))
            if i == index:
                chosen = scan
        if chosen is None:
            raise ScanError(f"{path}: {recording.n_rotations} rotations, no rotation {index}")
        info, pano = describe_scan(chosen, sensor, path)
        known = [t for t in stamps if t is not None]
        duration = known[-1] - known[0] if len(known) > 1 else 0.0
        rate = f"{(len(known) - 1) / duration:.2f} Hz" if duration > 0 else "-"
        info = {"recording": f"{recording.kind}" + (f", topic {recording.topic}" if recording.topic else ""),
                "rotations": f"{recording.n_rotations} (returns per rotation {min(points)}-{max(points)}; "
                             f"{recording.n_partial} partial turns dropped, {recording.n_skipped} "
                             "unreadable messages skipped)",
                "duration": f"{duration:.3f} s, {rate}",
                "shown": f"rotation {index}", **info}
        return info, pano
    if path.suffix.lower() in PANORAMA_SUFFIXES and not is_point_array(path):
        try:
            pano = read_panorama(path, sensor.height, sensor.width)
        except ScanError as refusal:
            return _other_array(path, refusal)
        if len(pano) == 1:
            pano = np.concatenate([pano, np.zeros_like(pano)])
        return {"read as": f"panorama {pano.shape[1]} x {pano.shape[2]} (as stored)",
                "panorama": _holes_text(hole_figures(pano[0]), pano.shape[1:])}, pano[:2]
    scan = load_scan(path, n_rings=sensor.n_rings, intensity_scale=intensity_scale)
    return describe_scan(scan, sensor, path)


def _other_array(path: Path, refusal: ScanError) -> tuple[dict, np.ndarray]:
    """An array that is neither a scan nor a panorama (the Sparse MPO's angle grid): what it
    holds, why the readers refuse it, and its first two channels drawn on their own range."""
    if path.suffix.lower() != ".npy":
        raise refusal
    array = np.load(path, allow_pickle=False)
    if array.ndim != 3 or not np.issubdtype(array.dtype, np.number):
        raise refusal
    channels = array if array.shape[0] <= 4 else np.moveaxis(array, 2, 0)
    drawn = np.stack([(c - c.min()) / max(float(np.ptp(c)), 1e-12) for c in channels[:2]])
    if len(drawn) == 1:
        drawn = np.concatenate([drawn, np.zeros_like(drawn)])
    ranges = "; ".join(f"channel {i}: {c.min():.4g} to {c.max():.4g}" for i, c in enumerate(channels))
    return {"read as": f"array {array.dtype} {array.shape}: not a scan or a panorama",
            "refused by the readers": str(refusal),
            "values": ranges, "drawn": "channels 0 and 1, each scaled to its own range"}, drawn


def reflectance_white(pano: np.ndarray) -> float:
    """The reflectance drawn white: 0.3, an HDL-32E's bright returns, or a brighter sensor's
    (KITTI's) 99th percentile over returns, so that its picture is not a white sheet."""
    returns = pano[1][pano[0] > 0]
    return max(0.3, float(np.percentile(returns, 99))) if returns.size else 0.3


def draw(path: Path, info: dict, pano: np.ndarray, out: Path, compare: str | None, sensor: Sensor
         ) -> Path:
    from ..viz.figures import plt, save, strips

    white = 0.3
    if "drawn" in info:  # not a panorama: its channels on their own range
        panels = [(f"{path.name}: channel {i}", pano[i], "viridis", 1.0) for i in range(2)]
    else:
        white = reflectance_white(pano)
        panels = [(f"{path.name}: depth (range / max range)", pano[0], "turbo", 0.4),
                  (f"{path.name}: reflectance (intensity / full scale, white at {white:.2f})", pano[1],
                   "gray", white)]
    if compare:
        from .projection import to_panorama
        from .synthetic.simulator import simulate_scan

        sim = to_panorama(simulate_scan(compare, 0, 3, 0, sensor), sensor)
        panels += [(f"simulated {compare}: depth", sim[0], "turbo", 0.4),
                   (f"simulated {compare}: reflectance", sim[1], "gray", white)]
    fig = strips([[panel] for panel in panels])
    path = save(fig, out)
    plt.close(fig)
    return path
