"""``python -m mpo_lightning.ledger OUTPUTS RESULTS``: keep what a table and a figure rest
on, each run's ``metrics.json`` (with its rotation curve) and ``gradcam.json`` (the Grad-CAM
figures' data) and the tables, from a folder of runs into a results ledger that git holds
(``results/``), in the same layout; from ``sim2real``'s folder also its scores on the real
scans (``eval.csv``, ``table.md``) and their Grad-CAM data (``explain/*.json``). A ledger is
a folder of runs without checkpoints: ``reproduce --outputs RESULTS`` skips the runs it holds
(same config key) and runs the rest, so a table too long for one session grows over several.
One ledger holds one training precision (``bf16-mixed`` and ``32-true`` runs have other
config keys): a run of another is refused, not mixed in.

``python -m mpo_lightning.ledger --rekey OUTPUTS``: make the keys of the runs under
OUTPUTS placeless in place, for a folder of runs written before 2026-12-17 (their keys held
the folder's path) and moved since, whose finished runs then count as done again."""

from __future__ import annotations

import argparse
from pathlib import Path

from .core.cli import run_tool
from .runs.ledger import keep, rekey


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.ledger", description=__doc__)
    ap.add_argument("outputs", type=Path, help="a folder of runs (reproduce's --outputs)")
    ap.add_argument("results", type=Path, nargs="?", help="the ledger, e.g. results/32-true")
    ap.add_argument("--rekey", action="store_true",
                    help="make the legacy config keys of OUTPUTS' runs placeless in place, copy nothing")
    args = ap.parse_args(argv)
    if args.rekey != (args.results is None):
        ap.error("give OUTPUTS and RESULTS to keep runs, or --rekey OUTPUTS alone")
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
