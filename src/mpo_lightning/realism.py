"""``python -m mpo_lightning.realism [--real DIR] [--sets N] [--scans N] [--out PNG]``: the
simulator against every real scan in ``DIR`` (default ``../shared/real``), as the framework
projects them: missing pixels and their per-row profile, isolated one-pixel holes, depth
quantiles and intensity / 255 quantiles over returns, per simulated category and per real
scan; for each real scan, the category whose missing-row profile is closest."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .core.cli import run_tool
from .core.errors import ConfigError
from .data.synthetic.realism import DEFAULT_REAL, compare, picture, table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.realism", description=__doc__)
    ap.add_argument("--real", type=Path, default=DEFAULT_REAL, help="folder of real scans")
    ap.add_argument("--sets", type=int, default=5)
    ap.add_argument("--scans", type=int, default=2)
    ap.add_argument("--out", type=Path, help="write the side-by-side picture here")
    ap.add_argument("--randomize", type=json.loads, default=None, metavar="JSON",
                    help="the simulated sensor as data.randomize would vary it, "
                         "e.g. '{\"speckle\": [0.1, 0.1]}'")
    args = ap.parse_args(argv)
    if not args.real.is_dir():
        raise ConfigError(f"{args.real}: no such folder (give --real)")
    print(table(compare(args.real, args.sets, args.scans, randomize=args.randomize)))
    if args.out:
        print(f"wrote {picture(args.real, args.out)}")
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
