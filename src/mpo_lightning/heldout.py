"""``python -m mpo_lightning.heldout ckpt=<model> [preset=quick] [seed=0] [json=FILE]``: a
checkpoint or an exported ONNX model on every scan of the held-out world
(``data/synthetic/heldout.py``: areas from generators of their own, never trained on),
simulated as the model's data was, on first use into the cache folder: accuracy, per category,
mean p(true), the confusion and the confident wrong answers. Choose methods on this and on
several seeds; the shared real scans are the final check."""

from __future__ import annotations

import sys
from pathlib import Path

from .core.cli import Option, parse_options, run_tool

OPTIONS = [
    Option("ckpt", help="a checkpoint or an exported .onnx model"),
    Option("preset", "quick", "scans per area: tiny (4), quick (20), small (30)",
           choices=("tiny", "quick", "small")),
    Option("seed", 0, "the held-out world's seed", int),
    Option("cache_dir", Path("data/cache"), "where the simulated world is kept", Path),
    Option("workers", 0, "processes simulating it (0: one per core)", int),
    Option("precision", "32", "a checkpoint's weights: 32, bf16 or auto", choices=("32", "bf16", "auto")),
    Option("json", None, "write the figures here", Path),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "heldout", __doc__)
    from .api.heldout import score_heldout, score_lines
    from .api.model import load_model

    model = load_model(args.ckpt, args.precision)
    scores = score_heldout(model, args.preset, args.seed, args.cache_dir, args.workers)
    scores.update(ckpt=str(args.ckpt), preset=args.preset, seed=args.seed)
    print("\n".join(score_lines(scores, model.classes)))
    if args.json:
        from .core.io import atomic_write_json

        atomic_write_json(args.json, scores)
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
