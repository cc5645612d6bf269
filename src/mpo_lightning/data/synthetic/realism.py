"""The simulator against real scans, as the framework projects them (the command:
``python -m mpo_lightning.realism``)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ... import CATEGORIES
from ...core.errors import ConfigError, ScanError
from ..inputs import read_as_panorama, scan_panorama
from ..projection import HDL32E, to_panorama
from ..recordings import is_recording, read_sequence
from .simulator import check_randomize, scan_setting, simulate_scan

DEFAULT_REAL = Path(os.environ.get("MPO_SHARED_DIR", Path(__file__).resolve().parents[5] / "shared")
                    ) / "real"
DEPTH_QUANTILES = (0.1, 0.5, 0.9)
INTENSITY_QUANTILES = (0.5, 0.9, 0.99)


def panorama_stats(panoramas: np.ndarray, has_reflectance: bool = True) -> dict:
    """panoramas: (N, 2, 32, 384) in [0, 1], 0 = no return."""
    from ..inspect import isolated_holes

    panoramas = panoramas.reshape(-1, *panoramas.shape[-3:])
    depth, refl = panoramas[:, 0], panoramas[:, 1]
    returns = depth > 0
    return {
        "missing": float((~returns).mean()),
        "missing_rows": (~returns).mean(axis=(0, 2)),
        "isolated": float(isolated_holes(depth).mean()),
        "depth_q": np.quantile(depth[returns], DEPTH_QUANTILES),
        "intensity_q": np.quantile(refl[returns], INTENSITY_QUANTILES) if has_reflectance else None,
        "texture": rank_texture(panoramas) if has_reflectance else None,
    }


def rank_texture(panoramas: np.ndarray, same: float = 0.05) -> np.ndarray:
    """How the reflectance varies, on the sensor-agnostic rank scale (``data.reflectance=rank``):
    the mean change of rank between horizontal and between vertical neighbours on one surface
    (depths within ``same`` of each other), and the spread (std) of the rows' mean ranks."""
    from ..inputs import rank_reflectance

    ranks = rank_reflectance(panoramas)
    depth, rank = panoramas[:, 0], ranks[:, 1]

    def change(axis):  # neighbours along ``axis``: views, no copies
        d, r = np.moveaxis(depth, axis, -1), np.moveaxis(rank, axis, -1)
        da, db = d[..., :-1], d[..., 1:]
        on = (da > 0) & (db > 0) & (np.abs(da - db) < same * np.maximum(da, db))
        return float(np.abs(np.diff(r, axis=-1))[on].mean()) if on.any() else float("nan")

    returns = depth > 0
    rows = np.where(returns.any(2), (rank * returns).sum(2) / np.maximum(returns.sum(2), 1), np.nan)
    return np.array([change(2), change(1), float(np.nanmean(np.nanstd(rows, axis=1)))])


def real_panoramas(folder: Path) -> dict[str, tuple[np.ndarray, bool]]:
    """Every readable scan in ``folder`` (a recording: its first rotation), projected as
    training data is; files that are not scans (the dataset's angle grid) are left out."""
    out = {}
    for path in sorted(folder.iterdir()):
        if path.suffix.lower() in (".md", ".txt"):
            continue
        try:
            if is_recording(path):
                scan = next(iter(read_sequence(path)))
                out[path.name] = (scan_panorama(scan, HDL32E, path), scan.has_intensity)
            else:
                pano, has_reflectance, _, _ = read_as_panorama(path, HDL32E)
                out[path.name] = (pano, has_reflectance)
        except ScanError:
            continue
    return out


def compare(real_dir: Path, n_sets: int = 5, n_scans: int = 2, seed: int = 0,
            randomize: dict | None = None) -> dict:
    """The real scans of ``real_dir`` against ``n_sets`` x ``n_scans`` simulated scans per
    category, with the simulated sensor randomised as ``data.randomize`` would (``randomize``;
    each scan projected onto the HDL-32E's 32 x 384)."""
    real = {name: panorama_stats(p[None], refl) for name, (p, refl) in real_panoramas(real_dir).items()}
    if not real:
        raise ConfigError(f"{real_dir}: no real scans found (give --real)")
    spec = check_randomize(randomize)

    def simulated_panorama(c, s, i):
        sensor, height, rings, intensity = scan_setting(spec, c, s, i, seed, HDL32E)
        points = simulate_scan(c, s, i, seed, sensor=sensor, height=height, roof_rings=rings,
                               intensity=intensity, open_streets=spec.get("open_streets", 0.0),
                               variety=spec.get("variety", 0.0),
                               areas_per_set=spec.get("areas_per_set", 1))
        return to_panorama(points, sensor)

    simulated = {}
    for c in CATEGORIES:
        panos = np.stack([simulated_panorama(c, s, i) for s in range(n_sets) for i in range(n_scans)])
        simulated[c] = panorama_stats(panos)
    for stats in real.values():
        mae = {c: float(np.abs(s["missing_rows"] - stats["missing_rows"]).mean())
               for c, s in simulated.items()}
        stats["closest"] = min(mae, key=mae.get)
        stats["row_mae"] = mae[stats["closest"]]
    return {"real": real, "simulated": simulated}


def table(result: dict) -> str:
    head = (f"{'':40s} {'missing':>7s} {'isolated':>8s}   depth q10 q50 q90   "
            "intensity/255 q50 q90 q99   rank texture h v rows   closest (row MAE)")
    lines = [head]

    def row(name, s, extra=""):
        iq = " ".join(f"{v:.3f}" for v in s["intensity_q"]) if s["intensity_q"] is not None else "-"
        tx = " ".join(f"{v:.3f}" for v in s["texture"]) if s["texture"] is not None else "-"
        return (f"{name:40s} {s['missing']:7.3f} {100 * s['isolated']:7.2f}%   "
                f"{' '.join(f'{v:.3f}' for v in s['depth_q']):17s}   {iq:25s}   {tx:21s}   {extra}")

    for name, s in result["real"].items():
        lines.append(row(f"real {name}", s, f"{s['closest']} ({s['row_mae']:.3f})"))
    for c, s in result["simulated"].items():
        lines.append(row(f"simulated {c}", s))
    return "\n".join(line.rstrip() for line in lines)


def picture(real_dir: Path, out: Path, seed: int = 0) -> Path:
    """Every real scan's depth and reflectance beside a simulated scan of each category."""
    from ...viz.figures import plt, save, strips

    panels = [(f"real {name}", p) for name, (p, _) in real_panoramas(real_dir).items()]
    panels += [(f"simulated {c}", to_panorama(simulate_scan(c, 0, 3, seed))) for c in CATEGORIES]
    fig = strips([[(f"{title}: depth", pano[0], "turbo", 0.4), ("reflectance", pano[1], "gray", 0.3)]
                  for title, pano in panels], width=16, row_height=0.62, fontsize=7)
    path = save(fig, out)
    plt.close(fig)
    return path


RANGE_EDGES = (0.0, 5.0, 10.0, 20.0, 40.0, np.inf)  # metres: the returns' range histogram
GROUND_BAND = 0.3  # metres: the first ground return of a column, from the floor under it


def geometry_stats(panoramas: np.ndarray, sensor=HDL32E) -> dict:
    """What a scene's shape does to a panorama, per scan then averaged: the share of pixels
    with no return, of the rows above the horizon that see open sky (no return), the share of
    returns that are ground (:func:`ground_returns`), and the returns' range histogram
    (``RANGE_EDGES``).
    panoramas: (N, 2, H, W) depth in [0, 1] of ``sensor.max_range``; rows' elevations from
    the sensor's field of view, top row first."""
    depth = panoramas.reshape(-1, *panoramas.shape[-3:])[:, 0].astype(np.float32) * sensor.max_range
    elevation = np.radians(np.linspace(sensor.fov_up, sensor.fov_down, depth.shape[1]))[None, :, None]
    returns = depth > 0
    below = np.broadcast_to(elevation < 0, depth.shape)
    on_ground = ground_returns(depth, elevation[0, :, 0], returns & below)
    ground = on_ground.sum((1, 2)) / np.maximum(returns.sum((1, 2)), 1)
    above = ~below[0]
    sky = (~returns[:, above]).mean(1) if above.any() else np.full(len(depth), np.nan)
    bins = np.digitize(depth, RANGE_EDGES[1:-1])  # each return's range bin
    counts = np.stack([((bins == k) & returns).sum((1, 2)) for k in range(len(RANGE_EDGES) - 1)], 1)
    ranges = counts / np.maximum(returns.sum((1, 2)), 1)[:, None]
    return {"missing": float((~returns).mean()), "sky": float(np.nanmean(sky)),
            "ground": float(ground.mean()), "ranges": ranges.mean(0),
            "missing_rows": (~returns).mean(axis=(0, 2))}


def compare_labelled(labels: Path, worlds: tuple[str, ...] = ("embedded", "heldout"),
                     n_sets: int = 5, n_scans: int = 2, seed: int = 0) -> list[dict]:
    """Each labelled real scan (a ``file,category[,sensor]`` CSV, read with its row's sensor)
    against ``n_sets`` x ``n_scans`` simulated scans of its own category from each world,
    simulated as that sensor and projected as the real scan is: :func:`geometry_stats` of each."""
    from ..labels import read_scan_labels
    from ..sensors import make_sensor

    out = []
    for item in read_scan_labels(labels):
        sensor = make_sensor(item.sensor or "hdl32e")
        pano, _, _, _ = read_as_panorama(item.shown, sensor)
        row = {"scan": str(item.shown), "category": item.category, "sensor": sensor.name,
               "real": geometry_stats(pano[None], sensor)}
        for world in worlds:
            panos = np.stack([to_panorama(simulate_scan(item.category, s, i, seed, sensor=sensor,
                                                        world=world), sensor)
                              for s in range(n_sets) for i in range(n_scans)])
            stats = geometry_stats(panos, sensor)
            stats["row_mae"] = float(np.abs(stats["missing_rows"] - row["real"]["missing_rows"]).mean())
            row[world] = stats
        out.append(row)
    return out


def geometry_table(rows: list[dict]) -> str:
    """One line per real scan and per world beside it: no-return, open-sky and ground shares,
    the range histogram, and the simulated rows' mean distance to the real per-row profile."""
    bins = " ".join(f"{a:g}-{b:g}" if np.isfinite(b) else f">{a:g}" for a, b in
                    zip(RANGE_EDGES, RANGE_EDGES[1:]))
    lines = [f"{'':44s} {'missing':>7s} {'sky':>5s} {'ground':>6s}   returns by range, m: {bins}"
             "   row profile MAE"]
    for r in rows:
        for name, s in [("real", r["real"])] + [(w, r[w]) for w in r if w not in ("scan", "category",
                                                                                     "sensor", "real")]:
            title = f"{Path(r['scan']).name} ({r['category']}, {r['sensor']})" if name == "real" \
                else f"  simulated {r['category']}, {name} world"
            mae = f"{s['row_mae']:.3f}" if "row_mae" in s else ""
            lines.append(f"{title:44s} {s['missing']:7.3f} {s['sky']:5.2f} {s['ground']:6.2f}   "
                         f"{' '.join(f'{v:.2f}' for v in s['ranges']):24s}   {mae}".rstrip())
    return "\n".join(lines)


def _floor(z: np.ndarray, sectors: int = 16, rows: int = 4) -> np.ndarray:
    """(N, H, W) heights below the horizon (NaN: none) -> (N, W) the floor under each column:
    the median height of the lowest ``rows`` rows with returns in its sector of ``sectors``
    (a tilted sensor's floor differs by sector)."""
    n, h, w = z.shape
    out = np.full((n, sectors), np.nan, np.float32)
    cut = z.reshape(n, h, sectors, w // sectors)
    seen = np.isfinite(cut).any(3)  # (N, H, sectors): rows with a return in the sector
    for k in range(n):  # a few scans, 16 sectors: no hot path
        for j in range(sectors):
            lowest = np.flatnonzero(seen[k, :, j])[-rows:]
            if len(lowest):
                out[k, j] = np.nanmedian(cut[k, lowest, j])
    return np.repeat(out, w // sectors, axis=1)


def ground_returns(depth: np.ndarray, elevation: np.ndarray, candidates: np.ndarray,
                   max_slope_deg: float = 10.0) -> np.ndarray:
    """(N, H, W) depths in metres, each row's elevation (radians, top row first) -> which
    returns are ground, as a ray ground filter labels them: up each column from the lowest
    row, a return is ground when the slope from the last ground return below it is under
    ``max_slope_deg`` (the first one's from the floor under it: :func:`_floor`, within
    ``GROUND_BAND``). A slope, not a height band: a tilted sensor or a sloping street is
    still ground, a wall or a car is not."""
    rho, z = depth * np.cos(elevation)[None, :, None], depth * np.sin(elevation)[None, :, None]
    floor = _floor(np.where(candidates, z, np.nan))
    last_rho, last_z = np.zeros_like(floor), floor.copy()
    first = np.ones(floor.shape, bool)
    out = np.zeros(depth.shape, bool)
    slope = np.tan(np.radians(max_slope_deg))
    for row in range(depth.shape[1] - 1, -1, -1):  # 32 rows, every column of every scan at once
        r, h, c = rho[:, row], z[:, row], candidates[:, row]
        step = np.abs(h - last_z) <= slope * np.maximum(r - last_rho, 1e-3)
        ok = c & np.where(first, np.abs(h - floor) < GROUND_BAND, step & (r > last_rho))
        out[:, row] = ok
        last_rho, last_z = np.where(ok, r, last_rho), np.where(ok, h, last_z)
        first &= ~ok
    return out
