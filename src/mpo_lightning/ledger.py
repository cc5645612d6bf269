"""``python -m mpo_lightning.ledger OUTPUTS RESULTS``: keep what a table and a figure rest
on, each run's ``metrics.json`` (with its rotation curve) and ``gradcam.json`` (the Grad-CAM
figures' data) and the tables, from a folder of runs into a results ledger that git holds
(``results/``), in the same layout; from ``sim2real``'s folder also its scores on the real
scans (``eval.csv``, ``table.md``) and their Grad-CAM data (``explain/*.json``). A ledger is
a folder of runs without checkpoints: ``reproduce outputs=RESULTS`` skips the runs it holds
(same config key) and runs the rest, so a table too long for one session grows over several.
One ledger holds one training precision (``bf16-mixed`` and ``32-true`` runs have other
config keys): a run of another is refused, not mixed in.

``python -m mpo_lightning.ledger rekey=true OUTPUTS``: make the keys of the runs under
OUTPUTS placeless in place, for a folder of runs written before 2026-12-17 (their keys held
the folder's path) and moved since, whose finished runs then count as done again."""

from __future__ import annotations

import sys
from pathlib import Path

from .core.cli import Option, parse_options, run_tool
from .core.errors import ConfigError
from .runs.ledger import keep, rekey

OPTIONS = [
    Option("outputs", help="a folder of runs (reproduce's outputs=)", kind=Path, positional=True),
    Option("results", None, "the ledger, e.g. results/32-true", Path, positional=True, nargs="?"),
    Option("rekey", False, "make the legacy config keys of OUTPUTS' runs placeless in place, "
           "copy nothing", bool),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "ledger", __doc__)
    if args.rekey != (args.results is None):
        raise ConfigError("give OUTPUTS and RESULTS to keep runs, or OUTPUTS rekey=true alone")
    if args.rekey:
        n = rekey(args.outputs)
        print(f"{args.outputs}: {n} runs' legacy config keys made placeless (in place)")
        return 0
    counts = keep(args.outputs, args.results)
    print(f"{args.results}: {counts['new']} new, {counts['updated']} updated, "
          f"{counts['unchanged']} unchanged (metrics.json and tables from {args.outputs}); "
          f"{counts['rekeyed']} runs' legacy config keys made placeless")
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
