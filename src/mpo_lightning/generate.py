"""``python -m mpo_lightning.generate``: write a synthetic MPO, either as scan files in the
dataset layout (``format=pcd``: ``<out>/<category>/set<NN>/scan<NNNNN>.pcd`` with intensity)
or straight into a cache (``format=cache``), in parallel with a progress bar."""

from __future__ import annotations

import sys
from pathlib import Path

from .core.cli import Option, parse_options, run_tool
from .data.synthetic.build import build_synthetic
from .data.synthetic.generate import write_scan_files

OPTIONS = [
    Option("out", kind=Path, help="output folder"),
    Option("preset", "small", "tiny | small | full"),
    Option("format", "cache", "scan files in the dataset layout, or a cache", choices=("cache", "pcd")),
    Option("seed", 0, "the world's seed", int),
    Option("workers", 0, "processes (0: one per core)", int),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "generate", __doc__)
    if args.format == "pcd":
        path = write_scan_files(args.out, args.preset, args.seed, args.workers)
    else:
        path = build_synthetic(args.out, args.preset, args.seed, workers=args.workers)
    print(f"wrote {path}")
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
