"""Real data into a cache (:mod:`.cache`): every scan of a dataset folder (files and
recordings), or the labelled spans of drives; resumable (an interrupted ingest keeps its
finished chunks), parallel, and what was assumed about each file said once per dataset."""

from __future__ import annotations

import json
import logging
import os
import shutil
from collections import Counter
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..core.errors import DatasetError, ScanError
from .building import partial_dir, run_resumable
from .cache import CACHE_VERSION, build_once, content_fingerprint, content_problem, scan_bytes, write_cache
from .inputs import assumptions, read_as_panorama, scan_panorama
from .layout import list_dataset
from .projection import HDL32E, Sensor
from .recordings import read_sequence

log = logging.getLogger(__name__)


def _ingest_chunk(entries: list[tuple], sensor: Sensor, on_bad_scan: str, reading: dict):
    out = np.empty((len(entries), 2, sensor.height, sensor.width), np.float16)
    rows, bad, k, dropped, notes = [], [], 0, 0, Counter()
    for category, s, n, path in entries:
        try:
            out[k], has_reflectance, n_nan, note = read_as_panorama(Path(path), sensor,
                                                                    reading["intensity_scale"])
        except ScanError as exc:
            if on_bad_scan != "skip":
                raise
            bad.append(str(exc))
            continue
        rows.append((category, s, n, str(path), int(has_reflectance)))
        dropped += n_nan
        notes[note] += 1
        k += 1
    return out[:k], rows, {"bad": bad, "dropped": dropped, "notes": notes}


def _ingest_recording(category: str, s: int, path: Path, sensor: Sensor, on_bad_scan: str,
                      reading: dict):
    """Every ``every_n``-th rotation of one recording, as the scans of set ``s``."""
    recording = read_sequence(path, reading["topic"], reading["every_n"], reading["intensity_scale"],
                              sensor.n_rings)
    panoramas, rows, dropped, notes = [], [], 0, Counter()
    try:
        for i, scan in enumerate(recording):
            panoramas.append(scan_panorama(scan, sensor, path).astype(np.float16))
            rows.append((category, s, i, f"{path}#{recording.n_rotations - 1}", int(scan.has_intensity)))
            dropped += scan.n_dropped
            notes[f"{recording.kind}: " + assumptions(scan, sensor)] += 1
    except ScanError as exc:
        if on_bad_scan != "skip":
            raise
        return (np.empty((0, 2, sensor.height, sensor.width), np.float16), [],
                {"bad": [str(exc)], "dropped": 0, "notes": notes})
    bad = [f"{path}: {recording.n_skipped} unreadable messages skipped (first: {recording.first_error})"
           ] if recording.n_skipped else []
    if not rows:
        raise DatasetError(f"{path}: no rotations read (set {s} of {category} would be empty)")
    return np.stack(panoramas), rows, {"bad": bad, "dropped": dropped, "notes": notes}


def _ingest_spans(recording: Path, spans: list, sets: list[int], sensor: Sensor, reading: dict,
                  labels: Path):
    """One recording's rotations that fall in its labelled spans (every ``every_n``-th inside
    each), as scans of the span's category and set; the rest skipped and counted."""
    from .spans import SpanClock

    clock = SpanClock(spans, recording, reading["every_n"])
    scans = read_sequence(recording, reading["topic"], 1, reading["intensity_scale"], sensor.n_rings)
    panoramas, rows, notes = [], [], Counter()
    for k, scan in enumerate(scans):
        if scan.timestamp is None:
            raise DatasetError(f"{recording}: rotation {k} has no time stamp, which a span label needs")
        i = clock.assign(scan.timestamp)
        if i is None:
            continue
        panoramas.append(scan_panorama(scan, sensor, recording).astype(np.float16))
        rows.append((spans[i].category, sets[i], k, f"{recording}#{k}", int(scan.has_intensity)))
        notes[f"{scans.kind}: " + assumptions(scan, sensor)] += 1
    clock.check(labels)
    empty = np.empty((0, 2, sensor.height, sensor.width), np.float16)
    return (np.stack(panoramas) if panoramas else empty), rows, {
        "bad": [], "dropped": 0, "notes": notes, "outside": clock.outside,
        "spans": {str(i): n for i, n in clock.kept.items()}}


def _ingest_job(kind: str, *args):
    return {"recording": _ingest_recording, "spans": _ingest_spans}.get(kind, _ingest_chunk)(*args)


def spans_fingerprint(labels: Path, sensor: Sensor = HDL32E, reading: dict | None = None,
                      spans: list | None = None) -> str:
    """What identifies a cache of labelled spans: the CSV's text, its recordings' files (names,
    sizes, times), the sensor and how they are read. ``spans``: the CSV's, if already read."""
    from .spans import read_span_labels

    spans = spans if spans is not None else read_span_labels(labels)
    recordings = sorted({str(s.recording) for s in spans})
    return content_fingerprint({"v": CACHE_VERSION, "labels": Path(labels).read_text(),
                         "listing": [(r, _listing_key(Path(r))) for r in recordings],
                         "sensor": asdict(sensor), "reading": _reading(reading)})


def ingest_spans(labels: Path, path: Path, sensor: Sensor = HDL32E, workers: int = 0,
                 reading: dict | None = None) -> Path:
    """The labelled spans of ``labels`` (:mod:`.spans`) as a cache at ``path`` (reused when
    current), one job per recording; the log and ``meta.json`` say how many rotations each
    span gave and how many fell outside every span."""
    from .spans import read_span_labels, set_indices

    labels, path, reading = Path(labels), Path(path), _reading(reading)
    spans = read_span_labels(labels)
    fingerprint = spans_fingerprint(labels, sensor, reading, spans)
    sets = set_indices(spans)
    recordings = list(dict.fromkeys(s.recording for s in spans))

    def build() -> Path:
        jobs = [("spans", r, spans, sets, sensor, reading, labels) for r in recordings]
        sizes = [_rotations_estimate(r, reading["every_n"]) for r in recordings]
        try:
            results = run_resumable(path, fingerprint, _ingest_job, jobs, sizes, scan_bytes(sensor),
                                    workers or min(os.cpu_count() or 1, 8), f"ingesting {labels}")
        except DatasetError:  # a span the recording does not hold: keep no empty build behind
            work = partial_dir(path)
            if work.is_dir() and not any(f.name != "build.json" for f in work.glob("*.json")):
                shutil.rmtree(work)
            raise
        kept = {int(i): n for r in results for i, n in r[2]["spans"].items()}
        outside = sum(r[2]["outside"] for r in results)
        table = []
        for i, (span, s) in enumerate(zip(spans, sets)):
            table.append({"line": span.line, "recording": str(span.recording), "start": span.start,
                          "end": span.end, "category": span.category, "set": span.set_name,
                          "set_index": s, "rotations": kept.get(i, 0)})
            log.info("%s:%d: %s %g-%g -> %s (set %s): %d rotations", labels, span.line,
                     span.recording.name, span.start, span.end, span.category, span.set_name,
                     kept.get(i, 0))
        log.info("%s: %d rotations outside every span skipped", labels, outside)
        rows = [row for r in results for row in r[1]]
        notes = sum((Counter(r[2]["notes"]) for r in results), Counter())
        meta = {"fingerprint": fingerprint, "kind": "spans", "root": str(labels), "n": len(rows),
                "sensor": asdict(sensor), "reading": reading, "read_as": dict(notes),
                "spans": table, "outside_spans": outside, "skipped": [], "nan_points_dropped": 0}
        return write_cache(path, [r[0] for r in results], rows, meta)

    return build_once(path, fingerprint, build)


def _listing_key(path: Path) -> list:
    """Names, sizes and times of a scan file, or of every file of a recording folder."""
    path = Path(path)
    files = sorted(f for f in path.rglob("*") if f.is_file()) if path.is_dir() else [path]
    return [(f.name, f.stat().st_size, f.stat().st_mtime_ns) for f in files]


def scans_fingerprint(root: Path, entries: list[tuple], sensor: Sensor = HDL32E,
                      on_bad_scan: str = "raise", reading: dict | None = None) -> str:
    """What identifies an ingested cache: the listing (names, sizes, times), the sensor and
    how files are read (intensity scale, every_n, topic)."""
    listing = [(str(Path(p).relative_to(root)), _listing_key(p)) for *_, p in entries]
    return content_fingerprint({"v": CACHE_VERSION, "listing": listing, "sensor": asdict(sensor),
                         "on_bad_scan": on_bad_scan, "reading": _reading(reading)})


def _reading(reading: dict | None) -> dict:
    return {"intensity_scale": "auto", "every_n": 1, "topic": None, **(reading or {})}


CHUNK_SCANS = 64  # scans per job of an ingest: what an interrupted one keeps (~3 MB)


def ingest(root: Path, path: Path, sensor: Sensor = HDL32E, workers: int = 0,
           on_bad_scan: str = "raise", category_dirs: dict | None = None,
           entries: list[tuple] | None = None, reading: dict | None = None,
           chunk_scans: int = CHUNK_SCANS) -> Path:
    """Project every scan under ``root`` into a cache at ``path`` (reused when current);
    ``entries``: its :func:`list_dataset`, when the caller has already listed it; ``reading``:
    ``intensity_scale``, ``every_n`` and ``topic`` (data.* keys). Resumable: an interrupted
    ingest keeps its finished chunks (a recording is one chunk) and continues from them."""
    entries = entries if entries is not None else list_dataset(root, category_dirs)
    reading = _reading(reading)
    fingerprint = scans_fingerprint(root, entries, sensor, on_bad_scan, reading)
    path = Path(path)
    return build_once(path, fingerprint, lambda: _ingest_files(
        root, path, fingerprint, entries, sensor, workers, on_bad_scan, reading, chunk_scans))


def _ingest_files(root, path, fingerprint, entries, sensor, workers, on_bad_scan, reading,
                  chunk_scans) -> Path:
    # the jobs depend on the listing only (not on the machine), so a resume finds them again
    files = [e for e in entries if e[2] is not None]
    jobs = [("files", files[i:i + chunk_scans], sensor, on_bad_scan, reading)
            for i in range(0, len(files), chunk_scans)]
    sizes = [len(j[1]) for j in jobs]
    recordings = [e for e in entries if e[2] is None]
    jobs += [("recording", c, s, p, sensor, on_bad_scan, reading) for c, s, n, p in recordings]
    sizes += [_rotations_estimate(p, reading["every_n"]) for *_, p in recordings]
    results = run_resumable(path, fingerprint, _ingest_job, jobs, sizes, scan_bytes(sensor),
                            workers or min(os.cpu_count() or 1, 8), f"ingesting {root}")
    bad = [b for r in results for b in r[2]["bad"]]
    for b in bad:
        log.warning("skipped bad scan: %s", b)
    n_nan = sum(r[2]["dropped"] for r in results)
    if n_nan:
        log.info("dropped %d NaN / inf points (no-return markers of organised clouds)", n_nan)
    notes = sum((Counter(r[2]["notes"]) for r in results), Counter())
    for note, n in notes.most_common():  # what was assumed, said once per dataset
        log.info("%s: %d scans read as: %s", root, n, note)
    rows = [row for r in results for row in r[1]]
    meta = {"fingerprint": fingerprint, "kind": "scans", "root": str(root), "n": len(rows),
            "sensor": asdict(sensor), "reading": reading, "read_as": dict(notes), "skipped": bad,
            "nan_points_dropped": n_nan}
    return write_cache(path, [r[0] for r in results], rows, meta)


def cache_without_source(path: Path, root: Path, sensor: Sensor = HDL32E,
                         reading: dict | None = None) -> dict:
    """The meta.json of the cache built from ``root``, when ``root`` is gone (a cache copied to
    a cluster without the scans): an intact cache is used as it is, a damaged or missing one
    is one line naming it and the command that rebuilds it."""
    try:
        meta = json.loads((path / "meta.json").read_text())
    except (OSError, ValueError):
        raise DatasetError(f"data.root={root}: no such directory (and no cache of it at {path})"
                           ) from None
    file = path / "panoramas.npy"
    problem = content_problem(path, meta) if file.is_file() else "panoramas.npy is missing"
    if problem is not None:
        raise DatasetError(
            f"{path}: {problem}, and its source data.root={root} is gone: put the scans back "
            f"there and run `python -m mpo_lightning.train data=mpo_sparse data.root={root}` "
            "to rebuild it")
    built = {"sensor": meta.get("sensor"), "reading": meta.get("reading")}
    wanted = json.loads(json.dumps({"sensor": asdict(sensor), "reading": _reading(reading)}))
    if built != wanted:
        differ = [k for k in built if built[k] != wanted[k]]
        raise DatasetError(f"{path}: built from data.root={root} (now gone) with another "
                           f"{' and '.join(differ)}: put the scans back there to rebuild it, or "
                           f"use the {' and '.join(differ)} it was built with")
    log.warning("data.root=%s is gone: using the cache built from it, %s (%s scans)", root, path,
                meta.get("n"))
    return meta


def _rotations_estimate(path: Path, every_n: int) -> int:
    """For the progress bar only: the rotations a recording will give."""
    path = Path(path)
    if path.is_dir():
        n = sum(1 for _ in path.rglob("*.bin")) or sum(
            f.stat().st_size for f in path.rglob("*") if f.is_file()) // 1_000_000
    else:
        n = path.stat().st_size // (200_000 if path.suffix.lower() == ".pcap" else 1_000_000)
    return max(1, n // every_n)
