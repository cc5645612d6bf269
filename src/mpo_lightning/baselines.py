"""``python -m mpo_lightning.baselines [outputs=DIR] [experiment_name=NAME] [folds=0..9]
[OVERRIDES ...]``: the hand-engineered baselines of the paper's uni-modal table (LBP, GIST,
Spin-Image, each into a grid-searched RBF-SVM), ``metrics.json`` per (approach, modality,
fold), in the layout the report reads. The data is the train config's with the same Hydra
overrides (``data.preset=quick``, ``data=mpo_sparse data.root=DIR``, ``paths.cache_dir=DIR``):
the SVMs read the very cache the CNNs train on."""

from __future__ import annotations

import sys
from pathlib import Path

from .core.cli import Option, parse_options, parse_range, run_tool, split_overrides
from .paper.baselines import run
from .runs.config import compose_train, datamodule

OPTIONS = [
    Option("outputs", Path("outputs"), "where the runs go", Path),
    Option("experiment_name", "unimodal", "the runs' folder under outputs"),
    Option("folds", "0..9", "folds: a..b, a,b or one"),
]


def main(argv: list[str] | None = None) -> int:
    own, overrides = split_overrides(sys.argv[1:] if argv is None else argv)
    args = parse_options(own, OPTIONS, "baselines", __doc__)
    dm = datamodule(compose_train(overrides))
    dm.prepare_data()
    run(args.outputs, args.experiment_name, parse_range(args.folds), dm.cache_path)
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
