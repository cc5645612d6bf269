"""Which run a config is, and what of it is already done: a finished run (its ``metrics.json``
holds the same config key) is skipped, a killed one resumes from ``checkpoints/last.ckpt``."""

from __future__ import annotations

import copy
import hashlib
import json
import logging
import os
import time
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict, read_write

log = logging.getLogger(__name__)


# Options added after runs were kept in the ledger, with their off value: a run that leaves them
# off keys as it did before they existed, so that it still counts as done.
LATER_OPTIONS = (("data", "reflectance", "raw"), ("data", "randomize", "falloff", None),
                 ("data", "randomize", "laser_gain", None), ("init_from", None), ("freeze", None),
                 ("data", "augment", "range_cut", None), ("data", "target", None),
                 ("data", "target_weight", 1.0), ("data", "randomize", "speckle", None),
                 ("data", "randomize", "albedo", None), ("data", "randomize", "open_streets", None),
                 ("variant", None), ("data", "mix_synthetic", 0.0), ("data", "rehearse", None),
                 ("data", "randomize", "variety", None), ("data", "augment", "sector_mix", None),
                 ("data", "randomize", "areas_per_set", None), ("data", "augment", "ray_drop", None),
                 ("model", "gate_typicality", 0.0), ("data", "world", "embedded"),
                 ("model", "gate_corrupt", None), ("model", "row_pool", "max"),
                 ("model", "gate_input", "pool5"), ("model", "gate_shrink", 1.0),
                 ("optim", "label_smoothing", 0.0), ("optim", "average_from", None))
# Options that keyed runs for a while before they joined LATER_OPTIONS: a run of those days holds
# a key with the option in, at its off value too, and still counts as done (config_keys).
KEYED_FOR_A_WHILE = (("data", "world", "embedded"),)  # 2026-12-23 to 2026-12-25


def config_key(cfg: DictConfig, resumable: bool = False, legacy: bool = False,
               keyed_for_a_while: bool = False) -> str:
    """What decides a run's result: the resolved config without paths, worker counts and the
    profiles' per-model lookups (``*_by_model``: what they pick is in the resolved fields).
    ``resumable``: what a checkpoint must share to be trained on: the same, less how long and
    with what callbacks (raising ``trainer.max_epochs`` continues a run). ``legacy``: the key
    of runs written before 2026-12-17, which held the run's folder in every path derived from
    it (checkpoint folder, logger, trainer root): a moved folder of runs trained again.
    ``keyed_for_a_while``: the key of the days when the options of ``KEYED_FOR_A_WHILE`` were
    keyed also at their off value."""
    c = OmegaConf.to_container(cfg if legacy else _placeless(cfg), resolve=True)
    optim = c.get("optim") or {}
    constant = optim.get("schedule", "constant") == "constant"
    if constant:  # the default: runs from before the key existed keep their key
        optim.pop("schedule", None)
    if resumable:
        c.pop("callbacks", None)
        for k in ("max_epochs", "min_epochs") if constant else ("min_epochs",):
            c.get("trainer", {}).pop(k, None)  # a cosine's length is its max_epochs
    for k in ("paths", "run_dir", "perf", "trust_checkpoint"):  # where and how, not what comes out
        c.pop(k, None)
    for k in [k for k in c if k.endswith("_by_model")]:  # one model's entry keys no other model
        c.pop(k)
    for k in ("cache_dir", "workers", "on_device"):
        c.get("data", {}).pop(k, None)
    for *parents, k, off in LATER_OPTIONS:  # at their off value: the key of before they existed
        if keyed_for_a_while and (*parents, k, off) in KEYED_FOR_A_WHILE:
            continue
        node = c
        for p in parents:
            node = node.get(p) or {}
        if k in node and node[k] == off:
            node.pop(k)
    c.get("trainer", {}).pop("benchmark", None)
    return hashlib.sha1(json.dumps(c, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _placeless(cfg: DictConfig) -> DictConfig:
    """``cfg`` with its places (``paths.*``, ``run_dir``) as placeholders, so that every path
    resolved from them is the same wherever the folder of runs lies."""
    c = copy.deepcopy(cfg)
    with read_write(c), open_dict(c):
        c.run_dir = "<run_dir>"
        for k in list(c.get("paths") or {}):
            c.paths[k] = f"<paths.{k}>"
    return c


def config_keys(cfg: DictConfig, resumable: bool = False) -> tuple[str, str, str]:
    """The run's key, its legacy key and its key of the days of ``KEYED_FOR_A_WHILE``
    (:func:`config_key`): a file of any is this run's."""
    return (config_key(cfg, resumable), config_key(cfg, resumable, legacy=True),
            config_key(cfg, resumable, keyed_for_a_while=True))


def finished_metrics(run_dir: Path, key: str | tuple[str, ...], fingerprint: str | None = None
                     ) -> dict | None:
    """The run's ``metrics.json`` when it was written for this config key (one of these
    keys) and, where ``fingerprint`` is given, on that data (the data's content: a simulator
    version or a scan folder that changed under the same config is other data), else None."""
    try:
        old = json.loads((Path(run_dir) / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if old.get("config_key") not in ((key,) if isinstance(key, str) else key):
        return None
    if fingerprint and old.get("data_fingerprint") not in (None, fingerprint):
        return None
    return old


def damaged_aside(path: Path, trust: bool = False) -> bool:
    """Whether ``path`` is damaged; a damaged one is moved aside (``<name>.corrupt-<time>``)
    with a warning. A checkpoint refused as unsafe raises: it is not ours to move."""
    return _good(path, trust) is None


def _good(path: Path, trust: bool) -> dict | None:
    """The checkpoint at ``path``, or None when damaged (then moved aside)."""
    from ..core.errors import CheckpointError
    from ..models.checkpoints import read_checkpoint

    try:
        return read_checkpoint(path, trust)
    except CheckpointError as exc:
        if "damaged" not in str(exc):
            raise
        aside = path.with_name(f"{path.name}.corrupt-{time.strftime('%Y%m%d-%H%M%S')}")
        os.replace(path, aside)
        log.warning("%s; moved aside to %s", exc, aside.name)
        return None


def resume_checkpoint(run_dir: Path, trust: bool = False,
                      key: str | tuple[str, ...] | None = None) -> Path | None:
    """The newest good checkpoint of a run that was stopped before it finished:
    ``last.ckpt``, else the previous epoch's, else ``best.ckpt``; damaged ones are moved
    aside. None good: the fold starts over. Checkpoints of another ``key`` (``config_key(cfg,
    resumable=True)``: other settings run in this folder) are moved aside, whole, as
    ``checkpoints.other-<time>``."""
    from ..callbacks.previous import PREVIOUS

    folder = Path(run_dir) / "checkpoints"
    for name in ("last.ckpt", PREVIOUS, "best.ckpt"):
        path = folder / name
        if not path.is_file():
            continue
        ckpt = _good(path, trust)
        if ckpt is None:
            continue
        keys = (key,) if isinstance(key, str) else key
        if keys is not None and ckpt.get("config_key", keys[0]) not in keys:
            aside = folder.with_name(f"checkpoints.other-{time.strftime('%Y%m%d-%H%M%S')}")
            os.replace(folder, aside)
            log.warning("%s is of other settings (config key %s, this run's %s): moved the "
                        "checkpoints aside to %s; the fold starts over", path,
                        ckpt.get("config_key"), keys[0], aside.name)
            return None
        return path
    if folder.is_dir() and any(folder.glob("*.corrupt-*")):
        log.warning("%s: no good checkpoint left: the fold starts over", folder)
    return None
