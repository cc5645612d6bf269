"""``python -m mpo_lightning.drive --out DIR``: a simulated drive through several places,
written as a KITTI sequence folder (``DIR/velodyne/000000.bin`` ..., ``DIR/times.txt``) that
``predict`` reads as one recording: ``--scans`` consecutive scans of each of ``--places`` (one
area each, ``--set``), ``--hz`` apart, intensity on KITTI's 0-1."""

from __future__ import annotations

import argparse
from pathlib import Path

from .core.cli import run_tool
from .data.synthetic.drive import write_drive


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.drive",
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
