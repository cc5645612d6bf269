"""One process per run folder: a second terminal or a re-submitted job on a running run's
folder stops at once instead of writing the same checkpoints and ``metrics.json``."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from filelock import FileLock, Timeout

from ..core.errors import MPOError

LOCK, HOLDER = ".run.lock", ".run.lock.pid"


class RunLocked(MPOError, RuntimeError):
    """Another live process holds the run folder (names it and the pid)."""


@contextlib.contextmanager
def run_lock(run_dir: Path):
    """Held for the whole run by rank 0 (DDP's other ranks run inside it). The OS drops the
    lock of a process that dies, so a lock left by a killed run is simply taken over."""
    if os.environ.get("LOCAL_RANK", "0") != "0" or os.environ.get("RANK", "0") != "0":
        yield
        return
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(run_dir / LOCK))
    try:
        lock.acquire(timeout=0)
    except Timeout:
        try:
            holder = (run_dir / HOLDER).read_text().strip()
        except OSError:
            holder = "?"
        raise RunLocked(f"{run_dir}: another process (pid {holder}) is running this run; wait for "
                        "it to finish or stop it") from None
    try:
        (run_dir / HOLDER).write_text(f"{os.getpid()}\n")
        yield
    finally:
        lock.release()
