"""``python -m mpo_lightning.gallery [--out docs/gallery] [--tensorboard DIR] [--set K]``:
per category, a simulated scan's depth and reflectance panoramas (as in the paper's example
figure) and a 3D view of its point cloud, to PNG and to TensorBoard."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import CATEGORIES
from .core.cli import run_tool
from .data.synthetic.gallery import category_figure
from .viz.figures import plt, save


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.gallery", description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("docs/gallery"))
    ap.add_argument("--tensorboard", type=Path, help="also write the figures as TensorBoard images")
    ap.add_argument("--set", type=int, default=0)
    ap.add_argument("--scan", type=int, default=3)
    args = ap.parse_args(argv)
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
