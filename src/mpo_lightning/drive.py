"""``python -m mpo_lightning.drive out=DIR``: a simulated drive through several places,
written as a KITTI sequence folder (``DIR/velodyne/000000.bin`` ..., ``DIR/times.txt``) that
``predict`` reads as one recording: ``scans=`` consecutive scans of each of ``places=`` (one
area each, ``set=``), ``hz=`` apart, intensity on KITTI's 0-1."""

from __future__ import annotations

import sys
from pathlib import Path

from . import CATEGORIES
from .core.cli import Option, parse_options, run_tool
from .data.synthetic.drive import write_drive

OPTIONS = [
    Option("out", kind=Path, help="the KITTI sequence folder"),
    Option("places", ["parking_out", "residential", "urban"], "categories, in driving order", list,
           CATEGORIES),
    Option("scans", 20, "scans per place", int),
    Option("set", 0, "the area of each category (0: fold 0's test set)", int),
    Option("hz", 2.0, "scans per second", float),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "drive", __doc__)
    out = write_drive(args.out, args.places, args.scans, args.set, args.hz)
    print(f"{out}: {args.scans} scans of each of {','.join(args.places)}")
    return 0


def cli() -> None:
    run_tool(main)


if __name__ == "__main__":
    cli()
