"""``python -m mpo_lightning.zoo``: parameter counts of every trainable architecture."""

import sys

from .core.cli import parse_options, run_tool
from .models import count_parameters, create, list_models, model_spec


def main(argv: list[str] | None = None) -> int:
    parse_options(sys.argv[1:] if argv is None else argv, [], "zoo", __doc__)  # --help; no options
    print(f"{'model':16s} {'1 channel':>12s} {'2 channels':>12s}")
    for name in list_models(trainable_from_scratch=True):
        counts = [count_parameters(create(name, in_channels=c))
                  if c == 2 or not model_spec(name).multimodal else None for c in (1, 2)]
        print(f"{name:16s} " + " ".join(f"{c:>12,d}" if c else f"{'-':>12s}" for c in counts))
    print("softmax_average / adaptive_fusion: the two members (vgg on depth + vgg_hcc_rwmp on "
          "reflectance), plus the gate for adaptive_fusion")
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
