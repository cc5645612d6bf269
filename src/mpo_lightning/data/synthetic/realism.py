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
                               intensity=intensity, open_streets=spec.get("open_streets", 0.0))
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
