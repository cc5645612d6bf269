"""The cache format: a dataset as one array file N x 2 x 32 x 384 (float16) plus an index table.

A cache is a folder ``panoramas.npy``, ``index.csv``, ``meta.json``, built under a temporary
name and renamed into place, so an interrupted build is never used. It is reused while its
fingerprint (the source listing, or the simulator's parameters, and the sensor) is unchanged,
and checked against the checksum its meta.json records. What fills one: :mod:`.ingestion` (scan
folders, recordings, labelled spans) and :mod:`.synthetic.build` (the simulator).
"""

from __future__ import annotations

import csv
import hashlib
import json
import logging
import os
import shutil
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from filelock import FileLock, Timeout

from .. import CATEGORIES
from ..core.errors import DatasetError
from .building import partial_dir
from .projection import Sensor

log = logging.getLogger(__name__)

CACHE_VERSION = 2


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


def content_fingerprint(payload: dict) -> str:
    blob = json.dumps(payload, sort_keys=True, default=str).encode()
    return hashlib.sha1(blob).hexdigest()[:12]


def is_current(path: Path, fingerprint: str) -> bool:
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


def write_cache(path: Path, parts: list[np.ndarray], rows: list[tuple], meta: dict) -> Path:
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


def build_once(path: Path, fingerprint: str, build: Callable[[], Path]) -> Path:
    """The cache at ``path`` holding ``fingerprint``'s content, built by ``build()`` where it is
    not: checked, then locked (one process builds a cache at a time; the others wait), checked
    again (the process waited for may have built it), and only then built."""
    path = Path(path)
    if is_current(path, fingerprint):
        return path
    with _building(path):
        if is_current(path, fingerprint):
            return path
        return build()


def scan_bytes(sensor: Sensor) -> int:
    return 2 * sensor.height * sensor.width * np.dtype(np.float16).itemsize
