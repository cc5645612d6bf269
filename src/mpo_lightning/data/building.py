"""Running a cache build's jobs in parallel, resumably.

Each finished job's panoramas and rows are kept in ``<cache>.partial/`` (one ``.npy`` and one
``.json`` per job, each renamed into place), so a build that is interrupted — kill -9, a full
disk, a pre-empted job — continues where it stopped and gives the cache, byte for byte, that an
uninterrupted build gives. The work folder is stamped with the build's fingerprint and job
layout: a build of anything else starts it over.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import shutil
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ..core.errors import DatasetError

log = logging.getLogger(__name__)


def _pool(workers: int):
    return ProcessPoolExecutor(max_workers=workers, mp_context=spawn_context())


def spawn_context():
    """A context that starts fresh interpreters (not fork: Open3D's and torch's thread pools do
    not survive one). Inside a joblib worker (``hydra/launcher=parallel``) the default start
    method is ``loky``, and the stdlib's spawned children, told to use it, die at start (joblib
    does not know them: BrokenProcessPool); loky's own context spawns them there."""
    if multiprocessing.get_start_method(allow_none=True) == "loky":
        from joblib.externals.loky.backend.context import get_context as loky_context

        return loky_context("loky")
    return multiprocessing.get_context("spawn")


def run_jobs(fn, jobs: list, workers: int, desc: str, total: int, initial: int = 0,
             on_result=None) -> list:
    """``fn(*job)`` for every job, ``workers`` processes at a time; each result's first item
    is its scans (the progress bar counts them). With ``on_result(i, result)`` the results are
    handed over as they come and not kept."""
    results = [None] * len(jobs)

    def done(i, result, bar):
        bar.update(len(result[0]))
        if on_result is None:
            results[i] = result
        else:
            on_result(i, result)

    with tqdm(total=total, initial=initial, desc=desc, unit="scan", dynamic_ncols=True) as bar:
        if workers <= 1 or len(jobs) <= 1:
            for i, job in enumerate(jobs):
                done(i, fn(*job), bar)
        else:
            with _pool(workers) as pool:
                futures = {pool.submit(fn, *job): i for i, job in enumerate(jobs)}
                for fut in as_completed(futures):
                    done(futures[fut], fut.result(), bar)
    return results


def partial_dir(path: Path) -> Path:
    return path.with_name(f"{path.name}.partial")


def _write_atomic(file: Path, write) -> None:
    tmp = file.with_name(f"{file.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        write(f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, file)


def check_free_space(path: Path, needed: int) -> None:
    """Refuse, before any work, a build that cannot fit on the cache's disk."""
    parent = path.parent
    parent.mkdir(parents=True, exist_ok=True)
    free = shutil.disk_usage(parent).free
    if needed > free:
        raise DatasetError(f"{path}: building this cache needs {_size(needed)} on {parent}, "
                           f"which has {_size(free)} free (free some, or point "
                           "data.cache_dir at a larger disk)")


def _size(n: int) -> str:
    return f"{n / 1e9:.1f} GB" if n >= 1e9 else f"{n / 1e6:.0f} MB"


def run_resumable(path: Path, fingerprint: str, fn, jobs: list, sizes: list[int], scan_bytes: int,
                  workers: int, desc: str) -> list[tuple[np.ndarray, list, dict]]:
    """Run ``fn(*job)`` -> (panoramas, rows, extra) for each job an earlier build of this
    fingerprint did not finish, keeping each result in ``<path>.partial/``; returns every job's
    (panoramas memory-mapped, rows, extra) in job order. ``sizes``: the scans each job is
    expected to give (for the disk check and the progress bar)."""
    work = partial_dir(path)
    stamp = json.dumps({"fingerprint": fingerprint, "sizes": sizes})
    if work.exists() and _read(work / "build.json") != stamp:
        shutil.rmtree(work)  # what was kept belongs to another build
    done = {k for k in range(len(jobs)) if (work / f"{k:05d}.json").is_file()}
    # the chunks still to write, and the cache assembled from all of them
    check_free_space(path, scan_bytes * (sum(sizes) + sum(s for k, s in enumerate(sizes) if k not in done)))
    work.mkdir(parents=True, exist_ok=True)
    (work / "build.json").write_text(stamp)
    if done:
        log.info("%s: resuming an interrupted build: %d of %d chunks (%d scans) were finished",
                 path, len(done), len(jobs), sum(sizes[k] for k in done))
    todo = [k for k in range(len(jobs)) if k not in done]

    def keep(i: int, result) -> None:
        panoramas, rows, extra = result
        k = todo[i]
        _write_atomic(work / f"{k:05d}.npy", lambda f: np.save(f, panoramas))
        # the .json comes last: it marks the chunk as finished
        _write_atomic(work / f"{k:05d}.json",
                      lambda f: f.write(json.dumps({"rows": rows, "extra": extra}).encode()))

    run_jobs(fn, [jobs[k] for k in todo], workers, desc, sum(sizes),
             initial=sum(sizes[k] for k in done), on_result=keep)
    out = []
    for k in range(len(jobs)):
        kept = json.loads((work / f"{k:05d}.json").read_text())
        rows = [tuple(r) for r in kept["rows"]]
        out.append((np.load(work / f"{k:05d}.npy", mmap_mode="r" if rows else None), rows,
                    kept["extra"]))
    return out


def _read(file: Path) -> str | None:
    try:
        return file.read_text()
    except OSError:
        return None
