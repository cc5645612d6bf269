"""``python -m mpo_lightning.realism [real=DIR] [sets=N] [scans=N] [out=PNG]``: the
simulator against every real scan in ``DIR`` (default ``../shared/real``), as the framework
projects them: missing pixels and their per-row profile, isolated one-pixel holes, depth
quantiles and intensity / 255 quantiles over returns, per simulated category and per real
scan; for each real scan, the category whose missing-row profile is closest.

``labels=CSV [worlds=embedded,heldout] [json=F]``: each labelled real scan (a ``predict
labels=`` CSV, read with its row's sensor) against its own category in each simulated world,
simulated as that sensor: no-return, open-sky and ground shares, the range histogram and the
per-row profile's distance."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from .core.cli import Option, parse_options, run_tool
from .core.errors import ConfigError
from .core.io import atomic_write_json
from .data.synthetic.realism import DEFAULT_REAL, compare, compare_labelled, geometry_table, picture, table

OPTIONS = [
    Option("real", DEFAULT_REAL, "folder of real scans", Path),
    Option("sets", 5, "simulated scanning sets per category", int),
    Option("scans", 2, "simulated scans per set", int),
    Option("out", None, "write the side-by-side picture here", Path),
    Option("randomize", None, "the simulated sensor as data.randomize would vary it, "
           "e.g. '{\"speckle\": [0.1, 0.1]}'", json.loads),
    Option("labels", None, "a labels CSV (file,category[,sensor]): each scan against its "
           "category in each world", Path),
    Option("worlds", ["embedded", "heldout"], "the simulated worlds beside labelled scans", list,
           choices=("embedded", "heldout")),
    Option("json", None, "write the labelled comparison here", Path),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "realism", __doc__)
    if args.labels is not None:
        rows = compare_labelled(Path(args.labels), tuple(args.worlds), args.sets, args.scans)
        print(geometry_table(rows))
        if args.json:
            atomic_write_json(Path(args.json), json.loads(json.dumps(rows, default=np.ndarray.tolist)))
            print(f"wrote {args.json}")
        return 0
    if not args.real.is_dir():
        raise ConfigError(f"{args.real}: no such folder (give --real)")
    print(f"assumed: every scan of {args.real} read as an HDL-32E (labels=<csv> with a sensor "
          "column reads each as its own)")
    print(table(compare(args.real, args.sets, args.scans, randomize=args.randomize)))
    if args.out:
        print(f"wrote {picture(args.real, args.out)}")
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
