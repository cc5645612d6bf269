"""The results ledger (``results/``): what a table and a figure rest on, each run's
``metrics.json`` and ``gradcam.json`` and the tables, kept from a folder of runs in the same
layout (the command: ``python -m mpo_lightning.ledger``, which says more)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from ..core.errors import ConfigError
from ..core.io import atomic_write_text

TABLE_SUFFIXES = (".md", ".csv", ".tex")
RUN_FILES = ("metrics.json", "gradcam.json")  # what a run wrote at test that tables and figures read
# what ``sim2real outputs=OUTPUTS`` wrote beside its run: the real scans' scores and table,
# the held-out world's scores, and each scan's Grad-CAM data (``explain data=`` draws it
# again; not the checkpoint)
SIM2REAL, SIM2REAL_FILES = "sim2real", ("eval.csv", "table.md", "heldout.json")


def _kept(rel: tuple[str, ...], tables: set[str]) -> bool:
    """Whether the file at ``rel`` (its path's parts under OUTPUTS) is one a ledger keeps."""
    name = rel[-1]
    if name in RUN_FILES or name in tables:
        return True
    return rel[0] == SIM2REAL and (
        (len(rel) == 2 and name in SIM2REAL_FILES)
        or (len(rel) == 3 and rel[1] == "explain" and name.endswith(".json")))


def _read(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: not a readable metrics.json ({exc})") from None


def precisions(root: Path) -> dict[str, Path]:
    """Each training precision of the runs under ``root``, with one run that has it (the
    SVM baselines have none)."""
    found: dict[str, Path] = {}
    for path in sorted(root.rglob("metrics.json")):
        if (p := _read(path).get("precision")) is not None:
            found.setdefault(str(p), path)
    return found


def _rekeyed(path: Path) -> str | None:
    """A run's ``metrics.json`` with its key made placeless, when it holds the legacy key that
    its folder's path was part of (:func:`~mpo_lightning.runs.resume.config_key`): recomputed
    from the run's own overrides (``status.json``) and checked against the key it holds, so
    that only a key this code derives is replaced. None when there is nothing to replace."""
    from .config import compose_train
    from .resume import config_keys

    metrics = _read(path)
    try:
        overrides = json.loads(path.with_name("status.json").read_text())["overrides"]
    except (OSError, ValueError, KeyError):  # no status to derive the key from: kept as it is
        return None
    if "config_key" not in metrics:
        return None
    new, legacy, _ = config_keys(compose_train(overrides))
    if metrics["config_key"] != legacy or new == legacy:
        return None
    return json.dumps({**metrics, "config_key": new}, indent=2, default=str) + "\n"


PLACEHOLDER = "OUTPUTS"  # where a ledger's run ran: the folder of runs, as the docs name it


def placeless(value, root: str):
    """``value`` (a ``metrics.json``'s JSON) with every path of the machine it ran on made a
    placeholder: ``root`` (the run's ``paths.output_root``, wherever it occurs: a member's
    command line too) and the root of any other run folder
    (``<root>/<experiment>/<model>/<modality>/fold=<k>/...``: a twin's) become ``OUTPUTS``, so
    that a ledger names no development machine's folder."""
    if isinstance(value, dict):
        return {k: placeless(v, root) for k, v in value.items()}
    if isinstance(value, list):
        return [placeless(v, root) for v in value]
    if not isinstance(value, str):
        return value
    root = root.rstrip("/")
    if root.startswith("/"):
        value = re.sub(re.escape(root) + r"(?=/|\s|$)", PLACEHOLDER, value)
    if value.startswith("/"):
        parts = Path(value).parts
        folds = [i for i, part in enumerate(parts) if part.startswith("fold=")]
        if folds and folds[0] >= 4:
            return "/".join((PLACEHOLDER, *parts[folds[0] - 3:]))
    return value


def _placeless_text(text: str) -> str:
    metrics = json.loads(text)
    config = metrics.get("config") or {}
    root = str((config.get("paths") or {}).get("output_root") or "")
    new = placeless(metrics, root)
    run_dir = str(config.get("run_dir") or "").rstrip("/") + "/"
    best = str(metrics.get("best_checkpoint") or "")
    if run_dir != "/" and best.startswith(run_dir):  # relative, as train writes it now
        new["best_checkpoint"] = best[len(run_dir):]
    return text if new == metrics else json.dumps(new, indent=2, default=str) + "\n"


def keep(outputs: Path, results: Path) -> dict[str, int]:
    """Copy every run's :data:`RUN_FILES`, every table and sim2real's :data:`SIM2REAL_FILES`
    and Grad-CAM data under ``outputs`` into ``results`` (``metrics.json`` :func:`placeless`);
    counts of the files ``new``, ``updated`` and ``unchanged``, and of the runs ``rekeyed`` (legacy keys,
    which held the folder's path, replaced by the placeless key, so that they count as done
    in the ledger too)."""
    from ..paper.tables import table_names

    if not outputs.is_dir():
        raise ConfigError(f"{outputs}: no such directory")
    mine, theirs = precisions(outputs), precisions(results) if results.is_dir() else {}
    if len(mine) > 1 or (mine and theirs and set(mine) != set(theirs)):
        (a, path_a), (b, path_b) = sorted({**theirs, **mine}.items())[:2]
        raise ConfigError(f"{path_b}: trained in {b}, {path_a} in {a}: one ledger holds one "
                          "precision (keep the other in its own folder)")
    tables = {f"{t}{s}" for t in table_names() for s in TABLE_SUFFIXES}
    # a run's figure data only once it finished (its metrics.json is written last): a run
    # still testing, or killed there, leaves nothing half-done in the ledger
    files = [p for p in sorted(outputs.rglob("*")) if p.is_file()
             and _kept(p.relative_to(outputs).parts, tables)
             and (p.name != "gradcam.json" or p.with_name("metrics.json").is_file())]
    counts = {"new": 0, "updated": 0, "unchanged": 0, "rekeyed": 0}
    for src in files:
        text = src.read_text()
        if src.name == "metrics.json" and (rekeyed := _rekeyed(src)) is not None:
            text, counts["rekeyed"] = rekeyed, counts["rekeyed"] + 1
        if src.name == "metrics.json":
            text = _placeless_text(text)
        dst = results / src.relative_to(outputs)
        state = "new" if not dst.is_file() else "unchanged" if dst.read_text() == text else "updated"
        if state != "unchanged":
            atomic_write_text(dst, text)
        counts[state] += 1
    return counts


def rekey(root: Path) -> int:
    """Replace, in place and atomically, every legacy key under ``root`` that
    :func:`_rekeyed` can recompute (a finished run's ``metrics.json``); the number replaced.
    A killed run's checkpoints keep their legacy key: its resume in the moved folder sets them
    aside and starts the fold over."""
    if not root.is_dir():
        raise ConfigError(f"{root}: no such directory")
    paths = sorted(root.rglob("metrics.json"))
    new = {p: text for p in paths if (text := _rekeyed(p)) is not None}  # all read before any write
    for path, text in new.items():
        atomic_write_text(path, text)
    return len(new)
