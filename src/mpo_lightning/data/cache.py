"""Datasets as one array file N x 2 x 32 x 384 (float16) plus an index table.

A cache is a folder ``panoramas.npy``, ``index.csv``, ``meta.json``, built under a temporary
name and renamed into place, so an interrupted build is never used. It is reused while its
fingerprint (the source listing, or the simulator's parameters, and the sensor) is unchanged.
"""

from __future__ import annotations

import csv
import hashlib
import json
import logging
import os
import re
import shutil
import time
from collections import Counter
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from filelock import FileLock, Timeout

from .. import CATEGORIES
from ..core.errors import DatasetError, ScanError
from .building import partial_dir, run_resumable
from .inputs import assumptions, read_as_panorama, scan_panorama
from .io import PANORAMA_SUFFIXES, SCAN_SUFFIXES
from .projection import HDL32E, Sensor, to_panorama
from .recordings import RECORDING_SUFFIXES, is_recording, read_sequence

log = logging.getLogger(__name__)

CACHE_VERSION = 2
# Folder names of the categories as found in the wild (the real distribution capitalises).
DEFAULT_CATEGORY_DIRS = {
    "coast": ["coast", "Coast"],
    "forest": ["forest", "Forest"],
    "parking_in": ["parking_in", "ParkingIn", "parkingin", "Parking_in", "indoor_parking"],
    "parking_out": ["parking_out", "ParkingOut", "parkingout", "Parking_out", "outdoor_parking"],
    "residential": ["residential", "Residential", "ResidentialArea"],
    "urban": ["urban", "Urban", "UrbanArea"],
}
_FLAT = re.compile(r"class(\d+)_set(\d+)_scan(\d+)\.npy$")


@dataclass
class Cache:
    panoramas: np.ndarray  # (N, 2, H, W) float16: depth, reflectance
    category: np.ndarray  # (N,) int, index into CATEGORIES
    set: np.ndarray  # (N,) int, 0-based set (area) of the category
    scan: np.ndarray  # (N,) int
    source: list[str]
    path: Path
    reflectance: np.ndarray | None = None  # (N,) bool: the scan had an intensity field


def load_cache(path: Path, mmap: bool = False) -> Cache:
    """A cache, checked against its meta.json first (see :func:`content_problem`)."""
    path = Path(path)
    try:
        meta = json.loads((path / "meta.json").read_text())
    except (OSError, ValueError):
        raise DatasetError(f"{path}: not a cache (no readable meta.json); the training command "
                           "that uses it rebuilds it") from None
    problem = content_problem(path, meta)
    if problem is not None:
        raise DatasetError(f"{path}: {problem}; run the training command again (it moves a damaged "
                           "cache aside and rebuilds it from the simulator or data.root)")
    pano = np.load(path / "panoramas.npy", mmap_mode="r" if mmap else None)
    with open(path / "index.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    cat = np.array([CATEGORIES.index(r["category"]) for r in rows], np.int64)
    refl = np.array([r.get("reflectance", "1") == "1" for r in rows], bool)
    return Cache(pano, cat, np.array([int(r["set"]) for r in rows]),
                 np.array([int(r["scan"]) for r in rows]), [r["source"] for r in rows], path, refl)


def _fingerprint(payload: dict) -> str:
    blob = json.dumps(payload, sort_keys=True, default=str).encode()
    return hashlib.sha1(blob).hexdigest()[:12]


def _is_current(path: Path, fingerprint: str) -> bool:
    """The cache at ``path`` holds this fingerprint's content, intact: a damaged one (cut
    short, bits flipped) is moved aside with one log line, and the caller rebuilds it."""
    try:
        meta = json.loads((path / "meta.json").read_text())
    except (OSError, ValueError):
        return False
    if meta.get("fingerprint") != fingerprint or not (path / "panoramas.npy").is_file():
        return False
    problem = content_problem(path, meta)
    if problem is None:
        return True
    aside = path.with_name(f"{path.name}.corrupt-{time.strftime('%Y%m%d-%H%M%S')}")
    os.replace(path, aside)
    log.warning("%s: %s; moved aside to %s and rebuilt from its source", path, problem, aside.name)
    return False


_VERIFIED: set = set()  # caches whose checksum this process has checked


def content_checksum(file: Path) -> str:
    """The blake2b digest a cache's meta.json records for its panoramas (read in 4 MB blocks)."""
    h = hashlib.blake2b(digest_size=16)
    with open(file, "rb") as f:
        while chunk := f.read(1 << 22):
            h.update(chunk)
    return h.hexdigest()


def content_problem(path: Path, meta: dict) -> str | None:
    """What is wrong with a cache's array file, or None: its size on every load, its
    BLAKE2b checksum on the first load of each cache by a process (~0.5 s per GB here)."""
    content = meta.get("content")
    if not content:
        return None  # written before checksums were recorded
    file = path / "panoramas.npy"
    size = file.stat().st_size
    if size != content["bytes"]:
        return f"panoramas.npy holds {size} bytes, its meta.json says {content['bytes']} (cut short?)"
    key = (str(path.resolve()), content["blake2b"])
    if key not in _VERIFIED:
        if content_checksum(file) != content["blake2b"]:
            return "panoramas.npy does not match the checksum in its meta.json (damaged)"
        _VERIFIED.add(key)
    return None


def _write_cache(path: Path, parts: list[np.ndarray], rows: list[tuple], meta: dict) -> Path:
    """Write into ``<path>.tmp-<pid>`` and rename: readers see all of it or nothing. The
    panoramas come in ``parts`` (memory-mapped chunks) and are streamed into one array file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    shape = (sum(len(p) for p in parts), *parts[0].shape[1:])
    out = np.lib.format.open_memmap(tmp / "panoramas.npy", mode="w+", dtype=np.float16, shape=shape)
    start = 0
    for part in parts:
        out[start:start + len(part)] = part
        start += len(part)
    out.flush()
    del out
    meta = {**meta, "content": {"bytes": (tmp / "panoramas.npy").stat().st_size,
                                "blake2b": content_checksum(tmp / "panoramas.npy")}}
    with open(tmp / "index.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["category", "set", "scan", "source", "reflectance"])
        w.writerows(rows)
    (tmp / "meta.json").write_text(json.dumps(meta, indent=2, default=str))
    if path.exists():
        old = path.with_name(f"{path.name}.old-{os.getpid()}")
        os.replace(path, old)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)
    shutil.rmtree(partial_dir(path), ignore_errors=True)
    return path


@contextmanager
def _building(path: Path):
    """One process builds a cache at a time; the others wait, then find it current."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(path.with_name(f".{path.name}.lock")))  # hidden: the folder lists caches
    try:
        lock.acquire(timeout=1)
    except Timeout:
        log.info("%s: another process is building this cache; waiting for it", path)
        lock.acquire()
    try:
        yield
    finally:
        lock.release()


def _scan_bytes(sensor: Sensor) -> int:
    return 2 * sensor.height * sensor.width * np.dtype(np.float16).itemsize


# ---------------------------------------------------------------- synthetic MPO


def _simulate_set(category: str, set_index: int, n: int, seed: int, sensor: Sensor,
                  randomize: dict | None = None):
    from .synthetic.simulator import scan_setting, simulate_scan

    randomize = randomize or {}
    out = np.empty((n, 2, sensor.height, sensor.width), np.float16)
    for i in range(n):  # each scan with its own sensor, mount and roof under data.randomize
        scan_sensor, height, rings, intensity = scan_setting(randomize, category, set_index, i, seed, sensor)
        points = simulate_scan(category, set_index, i, seed, scan_sensor, height, rings,
                               intensity=intensity, open_streets=randomize.get("open_streets", 0.0))
        out[i] = to_panorama(points, scan_sensor)
    return out, [(category, set_index, i, f"synthetic:{category}/{set_index}/{i}", 1)
                 for i in range(n)], {}


def synthetic_fingerprint(preset: str, seed: int = 0, sensor: Sensor = HDL32E,
                          randomize: dict | None = None) -> str:
    """What identifies a synthetic cache's content (checkpoints record it too)."""
    from .synthetic.simulator import INTENSITY_KEYS, SIM_VERSION, check_randomize

    what = {"v": CACHE_VERSION, "sim": SIM_VERSION, "preset": preset, "seed": seed,
            "sensor": asdict(sensor)}
    if randomize := check_randomize(randomize):  # off: the fingerprint of before it existed
        what["randomize"] = randomize
        if set(randomize) & set(INTENSITY_KEYS):  # since 2026-12-19 they leave the depth alone
            what["intensity"] = 2
    return _fingerprint(what)


def build_synthetic(path: Path, preset: str = "small", seed: int = 0, sensor: Sensor = HDL32E,
                    workers: int = 0, randomize: dict | None = None) -> Path:
    """The embedded synthetic MPO, simulated straight into a cache (reused when current)."""
    from .synthetic.simulator import check_randomize, scans_per_set

    counts = scans_per_set(preset)
    randomize = check_randomize(randomize)
    fingerprint = synthetic_fingerprint(preset, seed, sensor, randomize)
    path = Path(path)
    if _is_current(path, fingerprint):
        return path
    with _building(path):
        if _is_current(path, fingerprint):  # built by the process we waited for
            return path
        jobs = [(c, s, int(counts[ci, s]), seed, sensor, randomize)
                for ci, c in enumerate(CATEGORIES) for s in range(counts.shape[1])]
        log.info("simulating the synthetic MPO (%s, %d scans) into %s", preset, counts.sum(), path)
        results = run_resumable(path, fingerprint, _simulate_set, jobs, [j[2] for j in jobs],
                                _scan_bytes(sensor), workers or min(os.cpu_count() or 1, 8),
                                f"synthetic MPO ({preset})")
        rows = [row for r in results for row in r[1]]
        meta = {"fingerprint": fingerprint, "kind": "synthetic", "preset": preset, "seed": seed,
                "sensor": asdict(sensor), "randomize": randomize, "n": len(rows)}
        return _write_cache(path, [r[0] for r in results], rows, meta)


# ---------------------------------------------------------------- real scan folders


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def list_dataset(root: Path, category_dirs: dict | None = None) -> list[tuple]:
    """(category, set, scan, file) of every scan under ``root``, in either layout:
    ``<root>/<category>/<set>/<scan>`` or flat ``class{c}_set{sss}_scan{nnnnn}.npy`` files.
    A set that is one recording is one entry (category, set, None, recording)."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(f"data.root={root}: no such directory")
    flat = sorted(p for p in root.iterdir() if p.is_file() and _FLAT.search(p.name))
    if flat:
        return _list_flat(root, flat)
    names = {**DEFAULT_CATEGORY_DIRS, **(category_dirs or {})}
    entries = []
    for category in CATEGORIES:
        found = [root / n for n in names[category] if (root / n).is_dir()]
        if not found:
            raise DatasetError(
                f"{root}: category {category!r} is missing (looked for a folder named "
                f"{' or '.join(names[category])}; map other names with data.category_dirs)")
        cat_dir = found[0]
        # a set is a folder of scans, or one recording (a bag, a pcap: one drive)
        set_dirs = sorted((p for p in cat_dir.iterdir() if p.is_dir() or is_recording(p)),
                          key=lambda p: _natural_key(p.name))
        if not set_dirs:
            raise DatasetError(f"{cat_dir}: no sets (expected <category>/<set>/<scan> folders, or "
                               f"recordings: {', '.join(RECORDING_SUFFIXES)})")
        for s, set_dir in enumerate(set_dirs):
            if is_recording(set_dir):
                entries.append((category, s, None, set_dir))  # its rotations are found at ingest
                continue
            scans = sorted((p for p in set_dir.iterdir()
                            if p.is_file() and p.suffix.lower() in SCAN_SUFFIXES + PANORAMA_SUFFIXES),
                           key=lambda p: _natural_key(p.name))
            if not scans:
                raise DatasetError(f"{set_dir}: empty set (no .pcd/.ply/.bin/.npy/.npz scans)")
            stems = [p.stem for p in scans]
            if len(set(stems)) != len(stems):
                dup = next(p for p in scans if stems.count(p.stem) > 1)
                raise DatasetError(f"{dup}: duplicate scan id {dup.stem!r} in {set_dir} "
                                   "(two files for one scan)")
            entries += [(category, s, i, p) for i, p in enumerate(scans)]
    _check_sets(root, entries)
    return entries


def _list_flat(root: Path, files: list[Path]) -> list[tuple]:
    parsed = [(tuple(int(g) for g in _FLAT.search(p.name).groups()), p) for p in files]
    classes = sorted({c for (c, _, _), _ in parsed})
    if len(classes) != len(CATEGORIES):
        raise DatasetError(f"{root}: flat layout has classes {classes}, expected {len(CATEGORIES)}")
    # Set numbers are ranked within each category: a release that numbers sets across
    # categories (coast 1-10, forest 11-20, ...) still gives fold k set k of every category.
    sets = {c: sorted({s for (ci, s, _), _ in parsed if ci == c}) for c in classes}
    seen = set()
    entries = []
    for (c, s, n), p in parsed:
        if (c, s, n) in seen:
            raise DatasetError(f"{p}: duplicate scan id class{c} set{s} scan{n}")
        seen.add((c, s, n))
        entries.append((CATEGORIES[classes.index(c)], sets[c].index(s), n, p))
    _check_sets(root, entries)
    return entries


def _check_sets(root: Path, entries: list[tuple]) -> None:
    per_cat = {c: {e[1] for e in entries if e[0] == c} for c in CATEGORIES}
    n_sets = max(len(s) for s in per_cat.values())
    for c, sets in per_cat.items():
        if len(sets) != n_sets:
            raise DatasetError(f"{root}: category {c!r} has {len(sets)} sets, others {n_sets}; "
                               "every category needs the same sets for the folds")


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
    return _fingerprint({"v": CACHE_VERSION, "labels": Path(labels).read_text(),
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
    if _is_current(path, fingerprint):
        return path
    sets = set_indices(spans)
    recordings = list(dict.fromkeys(s.recording for s in spans))
    with _building(path):
        if _is_current(path, fingerprint):
            return path
        jobs = [("spans", r, spans, sets, sensor, reading, labels) for r in recordings]
        sizes = [_rotations_estimate(r, reading["every_n"]) for r in recordings]
        try:
            results = run_resumable(path, fingerprint, _ingest_job, jobs, sizes, _scan_bytes(sensor),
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
        return _write_cache(path, [r[0] for r in results], rows, meta)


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
    return _fingerprint({"v": CACHE_VERSION, "listing": listing, "sensor": asdict(sensor),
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
    if _is_current(path, fingerprint):
        return path
    with _building(path):
        if _is_current(path, fingerprint):  # built by the process we waited for
            return path
        return _ingest_locked(root, path, fingerprint, entries, sensor, workers, on_bad_scan,
                              reading, chunk_scans)


def _ingest_locked(root, path, fingerprint, entries, sensor, workers, on_bad_scan, reading,
                   chunk_scans) -> Path:
    # the jobs depend on the listing only (not on the machine), so a resume finds them again
    files = [e for e in entries if e[2] is not None]
    jobs = [("files", files[i:i + chunk_scans], sensor, on_bad_scan, reading)
            for i in range(0, len(files), chunk_scans)]
    sizes = [len(j[1]) for j in jobs]
    recordings = [e for e in entries if e[2] is None]
    jobs += [("recording", c, s, p, sensor, on_bad_scan, reading) for c, s, n, p in recordings]
    sizes += [_rotations_estimate(p, reading["every_n"]) for *_, p in recordings]
    results = run_resumable(path, fingerprint, _ingest_job, jobs, sizes, _scan_bytes(sensor),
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
    return _write_cache(path, [r[0] for r in results], rows, meta)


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
