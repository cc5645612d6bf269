"""``python -m mpo_lightning.report <dir> [--table table3|unimodal] [--out DIR]``: tables of
mean ± std test accuracy over folds from the ``metrics.json`` of any set of runs, beside the
paper's numbers (Markdown, printed; CSV; LaTeX). Missing folds show as missing. ``--gate``:
instead, the adaptive fusion's gate fold by fold (what its members get right on the gate's
data and on the test scans, and whether the gate trusted the right one), printed."""

from __future__ import annotations

import argparse
from pathlib import Path

from .core.cli import run_tool
from .core.errors import ConfigError
from .paper.tables import table_names, write_tables


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.report", description=__doc__)
    ap.add_argument("dir", type=Path, help="a folder of runs (searched for metrics.json)")
    ap.add_argument("--table", choices=table_names(), default="table3")
    ap.add_argument("--out", type=Path, help="where the tables go (default: dir)")
    ap.add_argument("--title", default="")
    ap.add_argument("--folds", type=int, default=10)
    ap.add_argument("--gate", action="store_true", help="the adaptive fusion's gate, per fold")
    args = ap.parse_args(argv)
    if not args.dir.is_dir():
        raise ConfigError(f"{args.dir}: no such directory")
    if args.gate:
        from .paper.gate import gate_table

        text = gate_table(args.dir)
        if not text:
            raise ConfigError(f"{args.dir}: no adaptive_fusion run with gate diagnostics")
        print(text)
        return 0
    write_tables(args.dir, args.table, args.out, args.title, args.folds)
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
