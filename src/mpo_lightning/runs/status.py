"""Run bookkeeping: a ``status.json`` per run, ``error.txt`` for a failed one, and the summary
that ends a multirun (which jobs failed, with their error), whatever the launcher."""

from __future__ import annotations

import json
import time
import traceback
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from ..core.io import atomic_write_json, atomic_write_text

_SWEEP: dict = {}


def write_status(run_dir: Path, status: str, **extra) -> None:
    atomic_write_json(Path(run_dir) / "status.json", {"status": status, "time": time.time(), **extra})


def record_failure(run_dir: Path, exc: BaseException, overrides: list[str]) -> None:
    text = "".join(traceback.format_exception(exc))
    atomic_write_text(Path(run_dir) / "error.txt", f"{type(exc).__name__}: {exc}\n\n{text}")
    write_status(run_dir, "failed", error=f"{type(exc).__name__}: {exc}", overrides=overrides)


class SweepSummary(Callback):
    """Notes where a multirun writes (runs in the launching process, for every launcher)."""

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        _SWEEP.update(dir=Path(config.hydra.sweep.dir), start=time.time())


def summarize() -> int:
    """Print the sweep's outcome; the number of failed jobs (0 when no multirun ran)."""
    if not _SWEEP:
        return 0
    statuses = []
    for path in sorted(_SWEEP["dir"].rglob("status.json")):
        try:
            s = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if s.get("time", 0) >= _SWEEP["start"] - 1:
            statuses.append((path.parent, s))
    failed = [(d, s) for d, s in statuses if s["status"] == "failed"]
    counts = {k: sum(s["status"] == k for _, s in statuses) for k in ("completed", "skipped", "failed")}
    print(f"sweep {_SWEEP['dir']}: {counts['completed']} completed, {counts['skipped']} skipped, "
          f"{counts['failed']} failed")
    for d, s in failed:
        print(f"  FAILED {d}: {s.get('error', '?')}  (details: {d / 'error.txt'})")
    return len(failed)
