"""A handful of labelled real scans as a training dataset (``data=labelled``): the labels CSV
that ``predict labels=`` scores (``file,category[,sensor][,set]``), each scan read and projected
as predict reads it (its row's sensor preset, or ``data.sensor``), into a cache.

Sets: the ``set`` column (integers >= 0; fold k tests set k), or else each scan its own set in
the CSV's order, so that fold k tests the CSV's k-th scan: leave-one-out, the protocol that
a few scans allow."""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..core.errors import ConfigError
from .cache import CACHE_VERSION, build_once, content_fingerprint, write_cache
from .inputs import read_as_panorama
from .labels import csv_rows, read_scan_labels
from .projection import Sensor
from .sensors import make_sensor

log = logging.getLogger(__name__)


def scan_sets(labels: Path, n: int) -> list[int]:
    """Each row's set: the CSV's ``set`` column, or the row's index (leave-one-out)."""
    fields, rows = csv_rows(Path(labels), "data.labels")
    if "set" not in fields:
        return list(range(n))
    out = []
    for line, row in rows:
        try:
            s = int(row["set"])
        except ValueError:
            s = -1
        if s < 0:
            raise ConfigError(f"{labels}:{line}: set {row['set']!r} is not an integer >= 0 (fold k "
                              "tests set k; leave the column out for one scan a fold)")
        out.append(s)
    if len(set(out)) < 2:
        raise ConfigError(f"{labels}: every scan is in set {out[0]}: a fold needs other sets to "
                          "train on")
    return out


def labelled_fingerprint(labels: Path, sensor: Sensor, reading: dict) -> str:
    """The CSV's text, its files (names, sizes, times), the sensor and how they are read."""
    items = read_scan_labels(labels, "data.labels")
    files = [(str(i.path), i.path.stat().st_size, i.path.stat().st_mtime_ns) for i in items]
    return content_fingerprint({"v": CACHE_VERSION, "labels": Path(labels).read_text(),
                                "files": files, "sensor": asdict(sensor),
                                "intensity_scale": reading["intensity_scale"]})


def ingest_labelled(labels: Path, path: Path, sensor: Sensor, reading: dict) -> Path:
    """The labelled scans of ``labels`` as a cache at ``path`` (reused while current); what was
    assumed about each kind of file is logged once, as an ingest does."""
    labels, path = Path(labels), Path(path)
    fingerprint = labelled_fingerprint(labels, sensor, reading)

    def build() -> Path:
        items = read_scan_labels(labels, "data.labels")
        sets = scan_sets(labels, len(items))
        panoramas, rows, notes = [], [], Counter()
        for item, s in zip(items, sets):
            own = make_sensor(item.sensor) if item.sensor else sensor
            pano, has_reflectance, _, note = read_as_panorama(item.shown, own,
                                                              reading["intensity_scale"])
            panoramas.append(pano.astype(np.float16)[None])
            rows.append((item.category, s, len(rows), str(item.shown), int(has_reflectance)))
            notes[note] += 1
        for note, n in notes.most_common():
            log.info("%s: %d scans read as: %s", labels, n, note)
        meta = {"fingerprint": fingerprint, "kind": "labelled", "root": str(labels),
                "n": len(rows), "sensor": asdict(sensor), "reading": reading,
                "read_as": dict(notes), "skipped": [], "nan_points_dropped": 0}
        return write_cache(path, panoramas, rows, meta)

    return build_once(path, fingerprint, build)
