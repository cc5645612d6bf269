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


def sweep_runs(overrides: list[str]) -> list[list[str]] | None:
    """The runs a basic sweep over these overrides launches, each as its overrides (Hydra's
    own parser: ``a,b``, ``range(...)``, ``choice(...)``); None when a sweep is not a list of
    values (an Optuna ``interval``: the sweeper chooses)."""
    import itertools

    from hydra.core.override_parser.overrides_parser import OverridesParser

    choices = []
    for o in OverridesParser.create().parse_overrides(list(overrides)):
        key = o.get_key_element()
        if not o.is_sweep_override():
            choices.append([f"{key}={o.get_value_element_as_str()}"])
        elif o.is_discrete_sweep():
            choices.append([f"{key}={v}" for v in o.sweep_string_iterator()])
        else:
            return None
    return [list(run) for run in itertools.product(*choices)]


def _duration(seconds: float) -> str:
    m, s = divmod(int(seconds), 60)
    return f"{m // 60}:{m % 60:02d}:{s:02d}"


class SweepSummary(Callback):
    """Notes where a multirun writes (in the launching process, for every launcher) and, after
    each job of an in-process sweep, one progress line: run i of N, elapsed, ETA."""

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        sweeper = str(config.hydra.sweeper.get("_target_", ""))
        runs = sweep_runs(config.hydra.overrides.task) if "BasicSweeper" in sweeper else None
        n = None if runs is None else len(runs)
        _SWEEP.update(dir=Path(config.hydra.sweep.dir), start=time.time(), total=n, done=0)

    def on_job_end(self, config: DictConfig, job_return, **kwargs) -> None:
        if not _SWEEP or "done" not in _SWEEP:
            return  # a job in a launcher's own process: the launching process counts nothing
        _SWEEP["done"] += 1
        i, n = _SWEEP["done"], _SWEEP["total"]
        elapsed = time.time() - _SWEEP["start"]
        eta = f", ETA {_duration(elapsed / i * (n - i))}" if n else ""
        print(f"sweep: run {i} of {n or '?'} done, elapsed {_duration(elapsed)}{eta}", flush=True)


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
    counts = {k: sum(s["status"] == k for _, s in statuses)
              for k in ("completed", "skipped", "failed", "stopped")}
    print(f"sweep {_SWEEP['dir']}: {counts['completed']} completed, {counts['skipped']} skipped, "
          f"{counts['failed']} failed" + (f", {counts['stopped']} stopped (SIGTERM; the same "
                                          "command resumes)" if counts["stopped"] else ""))
    for d, s in failed:
        print(f"  FAILED {d}: {s.get('error', '?')}  (details: {d / 'error.txt'})")
    return len(failed)
