"""``python -m mpo_lightning.inspect PATH [--out picture.png]``: what a scan file or a
recording was read as (format, fields, points dropped and why, intensity scale, ring, sensor),
its panorama's share of empty pixels and isolated holes, and for a recording its rotations,
duration and rate; ``--out`` draws the depth and reflectance panoramas (``--compare
CATEGORY`` adds a simulated scan of that category below them, projected the same way)."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CATEGORIES
from .core.cli import run_tool
from .data.inspect import draw, inspect
from .data.sensors import SENSORS, make_sensor


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.inspect", description=__doc__)
    ap.add_argument("path", type=Path)
    ap.add_argument("--out", type=Path, help="write the depth and reflectance panoramas as a picture")
    ap.add_argument("--sensor", default="hdl32e", help=f"preset: {', '.join(SENSORS)}")
    ap.add_argument("--rows", default="auto", choices=("auto", "ring", "elevation"))
    ap.add_argument("--intensity-scale", default="auto", help="auto, or the file's full scale (1, 255)")
    ap.add_argument("--topic", help="a bag's PointCloud2 topic (default: its only one)")
    ap.add_argument("--index", type=int, default=0, help="the rotation of a recording to show")
    ap.add_argument("--compare", choices=CATEGORIES, help="draw a simulated scan of this category below")
    args = ap.parse_args(argv)
    sensor = make_sensor({"preset": args.sensor, "rows": args.rows})
    info, pano = inspect(args.path, sensor, args.topic, args.intensity_scale, args.index)
    print(args.path)
    for key, value in info.items():
        print(f"  {key + ':':<26}{value}")
    if args.out:
        print(f"wrote {draw(args.path, info, pano, args.out, args.compare, sensor)}")
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
