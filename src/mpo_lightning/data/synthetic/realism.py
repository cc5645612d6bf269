"""``python -m mpo_lightning.data.realism [--real PANORAMA] [--sets N] [--scans N]``: how the
simulator's panoramas compare with a real Sparse MPO panorama, per category: the per-row share
of missing pixels (mean absolute difference to the real one) and the distribution of valid
depths (quantiles; median ratio)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ... import CATEGORIES
from ...core.errors import ConfigError
from ..io import read_panorama
from ..projection import to_panorama
from .simulator import simulate_scan

DEFAULT_REAL = Path(__file__).resolve().parents[5] / "shared" / "real" / "sparse_mpo_depth_sample.npy"
QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)


def depth_stats(depth: np.ndarray) -> dict:
    """depth: (..., 32, 384) in [0, 1], 0 = no return."""
    depth = depth.reshape(-1, *depth.shape[-2:])
    missing_rows = (depth == 0).mean(axis=(0, 2))
    valid = depth[depth > 0]
    return {"missing_rows": missing_rows, "missing": float((depth == 0).mean()),
            "quantiles": np.quantile(valid, QUANTILES) if valid.size else np.zeros(len(QUANTILES))}


def compare(real_path: Path, n_sets: int = 5, n_scans: int = 2, seed: int = 0) -> dict:
    real = depth_stats(read_panorama(real_path)[0])
    out = {"real": real}
    for c in CATEGORIES:
        panos = np.stack([to_panorama(simulate_scan(c, s, i, seed))[0]
                          for s in range(n_sets) for i in range(n_scans)])
        st = depth_stats(panos)
        st["row_mae"] = float(np.abs(st["missing_rows"] - real["missing_rows"]).mean())
        st["median_ratio"] = float(st["quantiles"][2] / real["quantiles"][2])
        out[c] = st
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.data.realism", description=__doc__)
    ap.add_argument("--real", type=Path, default=DEFAULT_REAL)
    ap.add_argument("--sets", type=int, default=5)
    ap.add_argument("--scans", type=int, default=2)
    args = ap.parse_args(argv)
    if not args.real.is_file():
        raise ConfigError(f"{args.real}: no such file (give --real)")
    r = compare(args.real, args.sets, args.scans)
    real = r["real"]
    q = " ".join(f"q{int(100 * p)}" for p in QUANTILES)
    print(f"{'':12s} {'missing':>8s} {'row MAE':>8s} {'median x':>9s}   depth quantiles ({q})")
    print(f"{'real':12s} {real['missing']:8.3f} {'':8s} {'':9s}   " +
          " ".join(f"{v:.3f}" for v in real["quantiles"]))
    for c in CATEGORIES:
        s = r[c]
        print(f"{c:12s} {s['missing']:8.3f} {s['row_mae']:8.3f} {s['median_ratio']:9.2f}   " +
              " ".join(f"{v:.3f}" for v in s["quantiles"]))
    best = min(CATEGORIES, key=lambda c: r[c]["row_mae"])
    print(f"closest category: {best} (row MAE {r[best]['row_mae']:.3f}, goal <= 0.10; "
          f"median ratio {r[best]['median_ratio']:.2f}, goal within 0.5-2)")
    print("per-row missing share, rows 0-31 (top to bottom):")
    print(f"{'real':12s} " + " ".join(f"{v:.2f}" for v in real["missing_rows"]))
    print(f"{best:12s} " + " ".join(f"{v:.2f}" for v in r[best]["missing_rows"]))
    return 0
