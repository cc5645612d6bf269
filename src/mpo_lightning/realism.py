"""``python -m mpo_lightning.realism [real=DIR] [sets=N] [scans=N] [out=PNG]``: the
simulator against every real scan in ``DIR`` (default ``../shared/real``), as the framework
projects them: missing pixels and their per-row profile, isolated one-pixel holes, depth
quantiles and intensity / 255 quantiles over returns, per simulated category and per real
scan; for each real scan, the category whose missing-row profile is closest."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .core.cli import Option, parse_options, run_tool
from .core.errors import ConfigError
from .data.synthetic.realism import DEFAULT_REAL, compare, picture, table

OPTIONS = [
    Option("real", DEFAULT_REAL, "folder of real scans", Path),
    Option("sets", 5, "simulated scanning sets per category", int),
    Option("scans", 2, "simulated scans per set", int),
    Option("out", None, "write the side-by-side picture here", Path),
    Option("randomize", None, "the simulated sensor as data.randomize would vary it, "
           "e.g. '{\"speckle\": [0.1, 0.1]}'", json.loads),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "realism", __doc__)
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
