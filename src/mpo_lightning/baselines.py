"""``python -m mpo_lightning.baselines [--outputs DIR] [--experiment-name NAME] [--folds 0..9]
[OVERRIDES ...]``: the hand-engineered baselines of the paper's uni-modal table (LBP, GIST,
Spin-Image, each into a grid-searched RBF-SVM), ``metrics.json`` per (approach, modality,
fold), in the layout the report reads. The data is the train config's with the same Hydra
overrides (``data.preset=quick``, ``data=mpo_sparse data.root=DIR``, ``paths.cache_dir=DIR``):
the SVMs read the very cache the CNNs train on."""

from __future__ import annotations

import argparse
from pathlib import Path

from .core.cli import parse_range, run_tool
from .paper.baselines import run
from .runs.config import compose_train, datamodule


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.baselines", description=__doc__)
    ap.add_argument("--outputs", type=Path, default=Path("outputs"))
    ap.add_argument("--experiment-name", default="unimodal")
    ap.add_argument("--folds", default="0..9")
    ap.add_argument("overrides", nargs="*", help="of the train config: data.preset=quick, ...")
    args = ap.parse_args(argv)
    dm = datamodule(compose_train(args.overrides))
    dm.prepare_data()
    run(args.outputs, args.experiment_name, parse_range(args.folds), dm.cache_path)
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
