"""``python -m mpo_lightning.heldout ckpt=<model> [preset=quick] [seed=0] [json=FILE]``: a
checkpoint or an exported ONNX model on every scan of the held-out world
(``data/synthetic/heldout.py``: areas from generators of their own, never trained on),
simulated as the model's data was, on first use into the cache folder: accuracy, per category,
mean p(true), the confusion and the confident wrong answers. Choose methods on this and on
several seeds; the shared real scans are the final check.

``randomize='{sensors: [hdl64e, os1-128], mount_height: [0.8, 2.0], roof_rings: [0, 2]}'``
senses each scan with a sensor, mount and roof drawn per scan (``data.randomize``'s sensor
options, YAML; its own cache): the held-out world as other robots would see it."""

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
    Option("randomize", None, "how each scan is sensed, drawn per scan: data.randomize's sensor "
           "options as a YAML mapping (default: as the model's data was)"),
    Option("json", None, "write the figures here", Path),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "heldout", __doc__)
    from .api.heldout import check_sensing, score_heldout, score_lines
    from .api.model import load_model

    randomize = check_sensing(_mapping(args.randomize)) if args.randomize else {}
    model = load_model(args.ckpt, args.precision)
    scores = score_heldout(model, args.preset, args.seed, args.cache_dir, args.workers,
                           randomize=randomize)
    scores.update(ckpt=str(args.ckpt), preset=args.preset, seed=args.seed)
    if randomize:
        scores["randomize"] = randomize
        print(f"sensed: each scan with {randomize}, drawn per scan")
    print("\n".join(score_lines(scores, model.classes)))
    if args.json:
        from .core.io import atomic_write_json

        atomic_write_json(args.json, scores)
    return 0


def _mapping(text: str) -> dict:
    import yaml

    from .core.errors import ConfigError

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"randomize={text!r}: not YAML ({str(e).splitlines()[0]})") from None
    if not isinstance(value, dict):
        raise ConfigError(f"randomize={text!r}: a mapping, e.g. '{{sensors: [hdl64e], roof_rings: [0, 2]}}'")
    return value


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
