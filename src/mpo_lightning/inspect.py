"""``python -m mpo_lightning.inspect PATH [out=picture.png]``: what a scan file or a
recording was read as (format, fields, points dropped and why, intensity scale, ring, sensor),
its panorama's share of empty pixels and isolated holes, and for a recording its rotations,
duration and rate; ``--out`` draws the depth and reflectance panoramas (``--compare
CATEGORY`` adds a simulated scan of that category below them, projected the same way)."""

from __future__ import annotations

import sys
from pathlib import Path

from . import CATEGORIES
from .core.cli import Option, parse_options, run_tool
from .data.inspect import draw, inspect
from .data.sensors import SENSORS, make_sensor

OPTIONS = [
    Option("path", help="a scan file or a recording", kind=Path, positional=True),
    Option("out", None, "write the depth and reflectance panoramas as a picture", Path),
    Option("sensor", "hdl32e", "sensor preset", choices=tuple(SENSORS)),
    Option("rows", "auto", "how points find their row", choices=("auto", "ring", "elevation")),
    Option("intensity_scale", "auto", "auto, or the file's full scale (1, 255)"),
    Option("topic", None, "a bag's PointCloud2 topic (default: its only one)"),
    Option("index", 0, "the rotation of a recording to show", int),
    Option("compare", None, "draw a simulated scan of this category below", choices=CATEGORIES),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "inspect", __doc__)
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
