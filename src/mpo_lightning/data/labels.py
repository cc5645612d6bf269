"""Labelled real scans: a CSV of ``file,category[,sensor]`` (paths relative to the CSV), what
``predict labels=`` scores a model on (``../shared/real_places.csv`` is one)."""

from __future__ import annotations

import csv
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .. import CATEGORIES
from ..core.errors import ConfigError, ScanError
from .sensors import SENSORS


@dataclass(frozen=True)
class Labelled:
    path: Path  # resolved: what an input file is matched by
    category: str
    sensor: str | None  # the scan's sensor preset, where the CSV says it
    shown: Path  # as the CSV names it, from the CSV's folder


def csv_rows(path: Path, option: str) -> tuple[list[str], Iterator[tuple[int, dict]]]:
    """A labels CSV's column names and its rows, ``(line, fields stripped)``, each row's
    ``category`` checked as it is reached; an unreadable file is one line naming ``option``."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{option}={path}: cannot read ({exc.strerror or exc})") from None
    reader = csv.DictReader(text.splitlines())

    def rows():
        for line, row in enumerate(reader, start=2):
            row = {k.strip(): (v or "").strip() for k, v in row.items() if k}
            if row["category"] not in CATEGORIES:
                raise ConfigError(f"{path}:{line}: category {row['category']!r} is not one of "
                                  f"{', '.join(CATEGORIES)}")
            yield line, row

    return [f.strip() for f in reader.fieldnames or []], rows()


def read_scan_labels(path: str | Path, option: str = "labels") -> list[Labelled]:
    """The rows of a labels CSV, each checked: its file exists, its category is one of ours,
    its sensor (optional) a preset. A bad row is refused in one line naming the CSV's line;
    an unreadable CSV in one naming ``option``, the key it was given by."""
    path = Path(path)
    fields, rows = csv_rows(path, option)
    if "file" not in fields or "category" not in fields:
        raise ConfigError(f"{path}: a labels CSV needs the columns file,category[,sensor] "
                          f"(found {','.join(fields) or 'nothing'})")
    out = []
    for line, row in rows:
        where = f"{path}:{line}"
        category, sensor = row["category"], row.get("sensor") or None
        if sensor is not None and sensor not in SENSORS:
            raise ConfigError(f"{where}: sensor {sensor!r} is not a preset ({', '.join(SENSORS)})")
        shown = path.parent / row["file"]
        if not shown.exists():
            raise ScanError(f"{where}: {row['file']} not found (paths are relative to the CSV)")
        out.append(Labelled(shown.resolve(), category, sensor, shown))
    if not out:
        raise ConfigError(f"{path}: no labelled scans")
    return out
