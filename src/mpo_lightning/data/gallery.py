"""``python -m mpo_lightning.data.gallery``: kept at this path for the commands that the README
shows; the code is :mod:`mpo_lightning.data.synthetic.gallery`."""

from ..core.cli import run_tool
from .synthetic.gallery import main


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
