"""``python -m mpo_lightning.draft_spans predictions=drive.csv out=spans.csv [min_s=5]``: a
first draft of a drive's span labels (``data=recordings data.labels=<csv>``) from ``predict``'s
rows of its rotations: each run of one category along the drive becomes a span (the smoothed
category where predict wrote one, ``smooth=hmm``), and a run shorter than ``min_s`` seconds
joins the run before it (the first, the run after it). The draft says what the model thinks,
not what the place is: check every span against the timeline figure, correct the categories and
boundaries, and delete what you cannot name. Times are the rotations' own stamps
(``start_stamp,end_stamp``); a span's boundary lies halfway between its runs' rotations."""

from __future__ import annotations

import csv
import os
import sys
from pathlib import Path

import numpy as np

from .core.cli import parse_key_values, run_tool
from .core.errors import ConfigError, DatasetError
from .core.io import atomic_write_text
from .viz.timeline import UNKNOWN

USAGE = "usage: python -m mpo_lightning.draft_spans predictions=<predict's CSV> out=<spans CSV> [min_s=5]"


def recording_rows(path: Path) -> dict[Path, list[tuple[float, str]]]:
    """Each recording's (time stamp, category) rows of a predict CSV, in time order."""
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            fields = reader.fieldnames or []
            rows = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DatasetError(f"{path}: cannot read predict's CSV ({exc})") from None
    missing = [c for c in ("file", "time", "category") if c not in fields]
    if missing:
        raise ConfigError(f"{path}: not predict's CSV (no {missing[0]} column)")
    smoothed = all(r.get("category_smoothed") for r in rows) and bool(rows)
    out: dict[Path, list[tuple[float, str]]] = {}
    for line, r in enumerate(rows, start=2):
        if not r["time"]:  # a single scan's row, not a recording's rotation
            continue
        file = Path(r["file"].split("#")[0])
        if not file.exists():
            raise DatasetError(f"{path}:{line}: recording {file} not found (relative to the "
                               "working directory, as predict wrote it)")
        try:
            t = float(r["time"])
        except ValueError:
            raise DatasetError(f"{path}:{line}: time {r['time']!r} is not a number") from None
        out.setdefault(file.resolve(), []).append((t, r["category_smoothed" if smoothed else "category"]))
    if not out:
        raise DatasetError(f"{path}: no rotation of a recording (rows with a time): predict's "
                           "rows of a bag, pcap or scan folder are what a draft is made of")
    return {k: sorted(v) for k, v in out.items()}


def draft(rotations: list[tuple[float, str]], min_s: float) -> list[tuple[float, float, str]]:
    """(start, end, category) spans of one recording's time-ordered rotations."""
    t = np.array([r[0] for r in rotations])
    cats = np.array([r[1] for r in rotations])
    starts = np.flatnonzero(np.r_[True, cats[1:] != cats[:-1]])  # where the category changes
    ends = np.r_[starts[1:] - 1, len(cats) - 1]
    runs = [[int(a), int(b), str(cats[a])] for a, b in zip(starts, ends)]  # [first, last, category]
    while len(runs) > 1:
        short = [k for k, (a, b, _) in enumerate(runs) if t[b] - t[a] < min_s]
        if not short:
            break
        k = short[0]
        into = k - 1 if k else 1
        runs[into][0], runs[into][1] = min(runs[into][0], runs[k][0]), max(runs[into][1], runs[k][1])
        del runs[k]
        merged = [runs[0]]
        for run in runs[1:]:  # neighbours of one category become one run
            if run[2] == merged[-1][2]:
                merged[-1][1] = run[1]
            else:
                merged.append(run)
        runs = merged
    half = float(np.median(np.diff(t))) / 2 if len(t) > 1 else 0.05
    edges = [t[0] - half] + [(t[b] + t[b + 1]) / 2 for _, b, _ in runs[:-1]] + [t[-1] + half]
    return [(float(edges[k]), float(edges[k + 1]), c) for k, (_, _, c) in enumerate(runs)]


def write_draft(predictions: Path, out: Path, min_s: float = 5.0) -> list[list[str]]:
    lines = [["recording", "start_stamp", "end_stamp", "category"]]
    for recording, rotations in recording_rows(predictions).items():
        name = os.path.relpath(recording, out.resolve().parent)  # the labels CSV's own convention
        # where the model abstained (predict's abstain=) no span is drafted: a gap to label by hand
        lines += [[name, f"{a:.6f}", f"{b:.6f}", c] for a, b, c in draft(rotations, min_s) if c != UNKNOWN]
    atomic_write_text(out, "".join(",".join(row) + "\n" for row in lines))
    return lines[1:]


def main(argv: list[str] | None = None) -> int:
    args = parse_key_values(sys.argv[1:] if argv is None else argv, ("predictions", "out"),
                            {"min_s": "5"}, USAGE)
    try:
        min_s = float(args["min_s"])
    except ValueError:
        raise ConfigError(f"min_s={args['min_s']!r}: a number of seconds") from None
    spans = write_draft(Path(args["predictions"]), Path(args["out"]), min_s)
    print(f"{len(spans)} spans drafted into {args['out']}: check each against the timeline "
          "figure before training on them")
    for name, a, b, c in spans:
        print(f"  {name}  {float(b) - float(a):7.1f} s  {c}")
    return 0


def cli() -> None:
    run_tool(main)


if __name__ == "__main__":
    cli()
