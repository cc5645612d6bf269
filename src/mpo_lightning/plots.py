"""``python -m mpo_lightning.plots rotation RUN_DIR_OR_CSV... out=FIG.png``: overlay the
rotation-robustness curves of several runs in one figure (the paper's rotation figure)."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from .core.cli import Option, parse_options, run_tool
from .viz.figures import rotation_curves, save


def _label(csv_path: Path) -> str:
    try:
        m = json.loads((csv_path.parent / "metrics.json").read_text())
        return f"{m['model']} ({m['modality']}, fold {m['fold']})"
    except (OSError, ValueError, KeyError):
        return str(csv_path.parent)


def load_curves(paths: list[str]) -> dict:
    """Curves of every ``rotation.csv`` given or found under the given run dirs; folds of the
    same model and modality are averaged."""
    found = []
    for p in map(Path, paths):
        found += [p] if p.is_file() else sorted(p.rglob("rotation.csv"))
    if not found:
        raise SystemExit(f"error: no rotation.csv under {' '.join(paths)}")
    groups: dict[str, list] = {}
    for f in found:
        with open(f, newline="") as fh:
            rows = list(csv.DictReader(fh))
        angle = np.array([float(r["angle_deg"]) for r in rows])
        acc = np.array([float(r["accuracy"]) for r in rows])
        groups.setdefault(_label(f).split(", fold")[0].rstrip(")") + ")", []).append((angle, acc))
    return {f"{k} [{len(v)} run{'s' if len(v) > 1 else ''}]": (v[0][0], np.mean([a for _, a in v], 0))
            for k, v in groups.items()}

OPTIONS = [
    Option("kind", help="the figure", choices=("rotation",), positional=True),
    Option("paths", help="run dirs (searched recursively) or rotation.csv files", positional=True, nargs="+"),
    Option("out", kind=Path, help="the figure's file"),
]


def main(argv: list[str] | None = None) -> int:
    args = parse_options(sys.argv[1:] if argv is None else argv, OPTIONS, "plots", __doc__)
    curves = load_curves(args.paths)
    save(rotation_curves(curves, "test accuracy vs. horizontal rotation"), Path(args.out))
    print(f"wrote {args.out} ({len(curves)} curves)")
    return 0


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
