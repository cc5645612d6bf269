"""``python -m mpo_lightning.report <dir> [table=table3|unimodal] [out=DIR]``: tables of
mean ± std test accuracy over folds from the ``metrics.json`` of any set of runs, beside the
paper's numbers (Markdown, printed; CSV; LaTeX). Missing folds show as missing. ``gate=true``:
instead, the adaptive fusion's gate fold by fold (what its members get right on the gate's
data and on the test scans, and whether the gate trusted the right one), printed."""

from __future__ import annotations

import sys
from pathlib import Path

from .core.cli import Option, parse_options, run_tool
from .core.errors import ConfigError
from .paper.tables import table_names, write_tables

OPTIONS = [
    Option("dir", help="a folder of runs (searched for metrics.json)", kind=Path, positional=True),
    Option("table", "table3", "which table", choices=tuple(table_names())),
    Option("out", None, "where the tables go (default: dir)", Path),
    Option("title", ""),
    Option("folds", 10, "folds a table has", int),
    Option("gate", False, "the adaptive fusion's gate, per fold, instead", bool),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "report", __doc__)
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
