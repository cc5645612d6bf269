"""Which run a config is, and what of it is already done: a finished run (its ``metrics.json``
holds the same config key) is skipped, a killed one resumes from ``checkpoints/last.ckpt``."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from omegaconf import DictConfig, OmegaConf


def config_key(cfg: DictConfig) -> str:
    """What decides a run's result: the resolved config without paths and worker counts."""
    c = OmegaConf.to_container(cfg, resolve=True)
    for k in ("paths", "run_dir", "perf"):  # where things go and how fast, not what comes out
        c.pop(k, None)
    for k in ("cache_dir", "workers", "on_device"):
        c.get("data", {}).pop(k, None)
    c.get("trainer", {}).pop("benchmark", None)
    return hashlib.sha1(json.dumps(c, sort_keys=True, default=str).encode()).hexdigest()[:16]


def finished_metrics(run_dir: Path, key: str) -> dict | None:
    """The run's ``metrics.json`` when it was written for this config key, else None."""
    try:
        old = json.loads((Path(run_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    return old if old.get("config_key") == key else None


def resume_checkpoint(run_dir: Path) -> Path | None:
    """``checkpoints/last.ckpt`` of a run that was stopped before it finished."""
    last = Path(run_dir) / "checkpoints" / "last.ckpt"
    return last if last.is_file() else None
