"""``python -m mpo_lightning.data.synthetic.drive --out DIR``: a simulated drive through several
places, written as a KITTI sequence folder (``DIR/velodyne/000000.bin`` ..., ``DIR/times.txt``)
that ``predict`` reads as one recording: ``--scans`` consecutive scans of each of ``--places``
(one area each, ``--set``), ``--hz`` apart, intensity on KITTI's 0-1."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ...core.cli import run_tool
from ...core.io import atomic_write_text
from .simulator import simulate_scan


def write_drive(out: Path, places: list[str], scans: int = 20, set_index: int = 0,
                hz: float = 2.0, first_scan: int = 200, seed: int = 0) -> Path:
    """The drive's folder; scans are numbered from ``first_scan`` of each area (poses the
    datasets' presets do not hold)."""
    velodyne = Path(out) / "velodyne"
    velodyne.mkdir(parents=True, exist_ok=True)
    k = 0
    for place in tqdm(places, desc="simulated drive", unit="place"):
        for i in range(scans):
            points = simulate_scan(place, set_index, first_scan + i, seed).astype(np.float32)
            points[:, 3] /= 255.0  # KITTI's reflectance is 0-1
            tmp = velodyne / f".{k:06d}.bin.tmp"
            points.tofile(tmp)
            tmp.replace(velodyne / f"{k:06d}.bin")
            k += 1
    atomic_write_text(Path(out) / "times.txt", "".join(f"{t / hz:.6e}\n" for t in range(k)))
    return Path(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.data.synthetic.drive",
                                 description=__doc__)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--places", default="parking_out,residential,urban",
                    help="comma-separated categories, in driving order")
    ap.add_argument("--scans", type=int, default=20, help="scans per place")
    ap.add_argument("--set", type=int, default=0, help="the area of each category (0: fold 0's test set)")
    ap.add_argument("--hz", type=float, default=2.0)
    args = ap.parse_args(argv)
    out = write_drive(args.out, args.places.split(","), args.scans, args.set, args.hz)
    print(f"{out}: {args.scans} scans of each of {args.places}")
    return 0


def cli() -> None:
    run_tool(main)


if __name__ == "__main__":
    cli()
