"""``python -m mpo_lightning.generate``: write a synthetic MPO, either as scan files in the
dataset layout (``--format pcd``: ``<out>/<category>/set<NN>/scan<NNNNN>.pcd`` with intensity)
or straight into a cache (``--format cache``), in parallel with a progress bar."""

from __future__ import annotations

import argparse
from pathlib import Path

from .core.cli import run_tool
from .data.synthetic.build import build_synthetic
from .data.synthetic.generate import write_scan_files


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.generate", description=__doc__)
    ap.add_argument("--out", required=True, type=Path, help="output folder")
    ap.add_argument("--preset", default="small", help="tiny | small | full (default: small)")
    ap.add_argument("--format", default="cache", choices=["cache", "pcd"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=0, help="processes (0: one per core)")
    args = ap.parse_args(argv)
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
