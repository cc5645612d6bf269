"""``python -m mpo_lightning.gallery [out=docs/gallery] [tensorboard=DIR] [set=K]``:
per category, a simulated scan's depth and reflectance panoramas (as in the paper's example
figure) and a 3D view of its point cloud, to PNG and to TensorBoard."""

from __future__ import annotations

import sys
from pathlib import Path

from . import CATEGORIES
from .core.cli import Option, parse_options, run_tool
from .data.synthetic.gallery import category_figure
from .viz.figures import plt, save

OPTIONS = [
    Option("out", Path("docs/gallery"), "the pictures' folder", Path),
    Option("tensorboard", None, "also write the figures as TensorBoard images here", Path),
    Option("set", 0, "the scanning set of every category", int),
    Option("scan", 3, "the scan of that set", int),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "gallery", __doc__)
    writer = None
    if args.tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(args.tensorboard))
    for c in CATEGORIES:
        fig = category_figure(c, args.set, args.scan)
        path = save(fig, args.out / f"{c}.png")
        if writer:
            writer.add_figure(f"gallery/{c}", fig)
        plt.close(fig)
        print(f"wrote {path}")
    if writer:
        writer.close()
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
