"""``python -m mpo_lightning.baselines [--outputs DIR] [--experiment NAME] [--preset P]
[--folds 0..9]``: the hand-engineered baselines of the paper's uni-modal table (LBP, GIST,
Spin-Image, each into a grid-searched RBF-SVM), ``metrics.json`` per (approach, modality,
fold), in the layout the report reads."""

from __future__ import annotations

import argparse
from pathlib import Path

from .core.cli import parse_range, run_tool
from .paper.baselines import run


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.baselines", description=__doc__)
    ap.add_argument("--outputs", type=Path, default=Path("outputs"))
    ap.add_argument("--experiment", default="unimodal")
    ap.add_argument("--preset", default="small")
    ap.add_argument("--folds", default="0..9")
    ap.add_argument("--cache-dir", type=Path, default=Path("data/cache"))
    args = ap.parse_args(argv)
    run(args.outputs, args.experiment, args.preset, parse_range(args.folds), args.cache_dir)
    return 0


if __name__ == "__main__":
    run_tool(main)
