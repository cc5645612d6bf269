"""``python -m mpo_lightning.reproduce table3|unimodal|figures [quick=true] [outputs=DIR]
[data=NAME] [data_root=DIR] [folds=0..9] [plan=true] [-- OVERRIDES]``: every run a paper table
needs, in dependency order, then the table; ``figures``: the uni-modal table's runs (what is
missing of them), then the paper's result figures in ``<outputs>/figures/``. The runs and rows
come from ``conf/table/<table>.yaml``, the training profile from ``conf/experiment/`` (``paper``,
or ``quick`` with ``quick=true``). Before it starts it prints its plan: runs, folds, what is
already done, and an estimate of the wall time from a short timing on this machine (``plan=true``:
only that). Finished runs are skipped and killed ones resume (see ``train``); a failed sweep
does not stop the others, and its folds show in the table as missing."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

from .core.cli import Option, override, parse_options, parse_range, run_tool, split_overrides
from .core.errors import ConfigError
from .paper.tables import load_table, table_names, write_tables
from .runs.estimate import estimate


def fold_composer():
    """``compose_train``, composing each run once rather than once per fold (Hydra takes
    ~1 s a compose: 100 runs' plan took minutes): a run's folds differ only in the root's
    ``fold``, which everything else interpolates (a test holds that for every config file),
    so a fold is a copy of the run's config with ``fold`` set."""
    import copy

    from .runs.config import compose_train

    composed: dict = {}

    def compose(overrides: list[str]):
        folds = [o.split("=", 1)[1] for o in overrides if o.startswith("fold=")]
        if not folds or not folds[-1].isdigit():
            return compose_train(overrides)
        rest = tuple(o for o in overrides if not o.startswith("fold="))
        if rest not in composed:
            composed[rest] = compose_train(list(overrides))
        cfg = copy.deepcopy(composed[rest])
        cfg.fold = int(folds[-1])
        return cfg

    return compose


def plan(table: str, common: list[str], folds: list[int], extra: list[str],
         siblings: tuple[str, ...] = ()) -> list[dict]:
    """Every run of the table: its overrides, config, whether it is already finished, and
    ``twin``: the run directory of the same run finished under a sibling experiment (another
    table's folder of the same profile), whose config differs only by that name."""
    from omegaconf import OmegaConf

    from .runs.config import datamodule
    from .runs.resume import config_key, config_keys, finished_metrics
    from .runs.status import sweep_runs

    compose = fold_composer()
    fingerprints: dict[str, str] = {}  # one per data config: a scan folder is listed once

    def fingerprint(cfg) -> str:
        data = OmegaConf.to_container(cfg.data, resolve=True)
        key = json.dumps({k: v for k, v in data.items() if k not in ("fold", "modality")},
                         sort_keys=True, default=str)
        if key not in fingerprints:
            fingerprints[key] = datamodule(cfg).fingerprint()
        return fingerprints[key]

    def finished(overrides: list[str]):
        """(config, done, the precision of a metrics.json of other settings found there)."""
        cfg = compose(overrides)
        fp = fingerprint(cfg)  # also checks every run's data: a bad data.root fails here, in one line
        run_dir = Path(cfg.run_dir)
        if not (run_dir / "metrics.json").is_file():  # no key to compare: none computed
            return cfg, False, None
        # the older keys only where the key does not match (resolving a config takes ~0.1 s)
        if (finished_metrics(run_dir, config_key(cfg), fp) is not None
                or finished_metrics(run_dir, config_keys(cfg)[1:], fp) is not None):
            return cfg, True, None
        try:
            other = json.loads((run_dir / "metrics.json").read_text()).get("precision") or "?"
        except (OSError, ValueError):
            other = "?"
        return cfg, False, other

    runs = []
    for sweep in load_table(table)["sweeps"]:
        for run in sweep_runs(list(sweep)):
            for k in folds:
                cfg, done, stale = finished([*common, *run, f"fold={k}", *extra])
                twin = None
                for name in () if done or Path(cfg.run_dir).exists() else siblings:
                    named = [o if not o.startswith("experiment_name=") else f"experiment_name={name}"
                             for o in common]
                    other, other_done, _ = finished([*named, *run, f"fold={k}", *extra])
                    if other_done:
                        twin = Path(other.run_dir)
                        break
                runs.append({"sweep": sweep, "overrides": run, "fold": k, "cfg": cfg,
                             "done": done, "twin": twin, "stale": stale})
    members_without_checkpoint(runs)
    return runs


def members_without_checkpoint(runs: list[dict]) -> None:
    """Mark the members whose ``best.ckpt`` a member fusion still to run will load, but that
    have none: a twin without it (a ledger keeps no checkpoints) is trained here instead of
    adopted (``no_checkpoint``: "twin"); a finished run without it is only named ("done"):
    ``train`` skips a finished run, and its fusions fail until the checkpoint is there."""
    from .models import model_spec

    needed = {os.path.normpath(str(r["cfg"].model.members[m].ckpt))
              for r in runs if not r["done"] and model_spec(r["cfg"].model.name).needs_members
              for m in ("depth", "reflectance")}
    for r in runs:
        best = Path(r["cfg"].run_dir) / "checkpoints" / "best.ckpt"
        if os.path.normpath(str(best)) not in needed or best.is_file():
            continue
        if r["twin"] is not None and not (r["twin"] / "checkpoints" / "best.ckpt").is_file():
            r["twin"], r["no_checkpoint"] = None, "twin"
        elif r["done"]:
            r["no_checkpoint"] = "done"


def checkpoint_note(runs: list[dict]) -> None:
    """Say which members :func:`members_without_checkpoint` marked, and what follows."""
    twins = [r for r in runs if r.get("no_checkpoint") == "twin"]
    done = [r for r in runs if r.get("no_checkpoint") == "done"]
    if twins:
        print(f"  {len(twins)} runs finished in another table's folder have no best.ckpt, which "
              f"this table's member fusions load: trained here (first: {twins[0]['cfg'].run_dir})",
              flush=True)
    if done:
        print(f"  {len(done)} finished runs have no best.ckpt, which this table's member fusions "
              f"load (a ledger keeps no checkpoints): those fusions fail until it is there; "
              f"delete such a run's metrics.json to train it again (first: "
              f"{done[0]['cfg'].run_dir})", flush=True)


PRECISION_FOLDER = re.compile(r"(bf16|16|32|64)-(true|mixed)")


def folder_precision(outputs: Path, extra: list[str]) -> list[str]:
    """``extra`` with ``trainer.precision=<name>`` where the folder is named for a precision
    (a ledger, ``results/<precision>/``) and no precision is given: the default follows the
    machine (bf16 where it is fast), and a ledger of 32-true runs would be planned as not done
    and trained again, into itself, in bf16."""
    name = Path(outputs).name
    given = any(o.lstrip("+").startswith("trainer.precision=") for o in extra)  # also ++key=
    if not PRECISION_FOLDER.fullmatch(name) or given:
        return extra
    print(f"precision: {name}, the folder's ({outputs}; a ledger holds one precision; "
          "-- trainer.precision=... to choose)", flush=True)
    return [*extra, f"trainer.precision={name}"]


def stale_note(runs: list[dict]) -> None:
    """Say which runs hold a ``metrics.json`` of other settings (they train again), and when
    its precision is not this plan's, how to count them: ``trainer.precision`` defaults to what
    the machine does fast, so a ledger of one machine is other settings on the next."""
    stale = [r for r in runs if r.get("stale")]
    if not stale:
        return
    print(f"  {len(stale)} runs hold a metrics.json of other settings: they train again "
          f"(first: {stale[0]['cfg'].run_dir})", flush=True)
    mine = str(stale[0]["cfg"].trainer.precision)
    theirs = sorted({r["stale"] for r in stale} - {mine, "?"})
    if theirs:
        print(f"  those were trained in {', '.join(theirs)}, this plan trains in {mine} "
              "(trainer.precision, by default what this machine does fast); to count them: "
              f"-- trainer.precision={theirs[0]}", flush=True)


def adopt_twin(run: dict) -> None:
    """A finished twin run (see :func:`plan`) made this table's run: its directory copied into
    place, the checkpoints hard-linked (copied across file systems), its ``metrics.json``
    rewritten for this config (key, checkpoint path, ``reused_from``); built beside and
    renamed, so a stop leaves nothing half-written. Only checkpoints are linked: they are
    only ever replaced by a rename, never written in place, while a log is appended to and a
    lock file is locked by its inode, so neither run can change or block the other."""
    import json
    import shutil

    from .core.io import atomic_write_json
    from .runs.lock import HOLDER, LOCK
    from .runs.resume import config_key

    def link_checkpoints(src, dst):
        if str(src).endswith(".ckpt"):
            try:
                return os.link(src, dst)
            except OSError:
                pass
        shutil.copy2(src, dst)

    target, twin = Path(run["cfg"].run_dir), run["twin"]
    partial = target.with_name(f".{target.name}.adopting")
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(twin, partial, copy_function=link_checkpoints,
                    ignore=shutil.ignore_patterns(LOCK, HOLDER))
    metrics = json.loads((twin / "metrics.json").read_text())
    best = metrics.get("best_checkpoint")  # relative to the run folder (older runs: absolute)
    if best and Path(best).is_absolute() and Path(best).is_relative_to(twin):
        metrics["best_checkpoint"] = str(Path(best).relative_to(twin))
    metrics.update(config_key=config_key(run["cfg"]), reused_from=str(twin))
    atomic_write_json(partial / "metrics.json", metrics)
    partial.rename(target)


def _hms(seconds: float) -> str:
    h, rem = divmod(int(seconds), 3600)
    return f"{h} h {rem // 60} min" if h else f"{rem // 60} min {rem % 60} s"


FIGURES_TABLE = "unimodal"  # the runs the figures are drawn from


def run(table: str, outputs: Path, quick: bool, data: str, data_root: str | None, folds: str,
        extra: list[str], plan_only: bool = False) -> int:
    figures = table == "figures"
    table = FIGURES_TABLE if figures else table
    spec = load_table(table)
    experiment_name = f"{table}_quick" if quick else table
    profile = "quick" if quick else "paper"
    common = [f"experiment={profile}", f"experiment_name={experiment_name}",
              override("paths.output_root", outputs), f"data={data}",
              *([f"data.root={data_root}"] if data_root else [])]
    extra = folder_precision(outputs, extra)
    fold_list = parse_range(folds)
    siblings = tuple(f"{t}_quick" if quick else t for t in table_names() if t != table)
    runs = plan(table, common, fold_list, extra, siblings)
    done, reused = sum(r["done"] for r in runs), sum(r["twin"] is not None for r in runs)
    print(f"plan: {table} ({profile} profile), {len(spec['sweeps'])} sweeps, {len(runs)} runs "
          f"over folds {folds}; {done} already done"
          + (f", {reused} finished in another table's folder (reused, not trained again)"
             if reused else ""), flush=True)
    for sweep in spec["sweeps"]:
        mine = [r for r in runs if r["sweep"] == sweep]
        print(f"  {' '.join(sweep):60s} {len(mine):3d} runs, {sum(r['done'] for r in mine):3d} done"
              + (f", {n} reused" if (n := sum(r["twin"] is not None for r in mine)) else ""))
    stale_note(runs)
    checkpoint_note(runs)
    left = len(runs) - done - reused
    if left:
        print("estimate: timing each model's training step and test here (seconds a model)",
              flush=True)
    seconds = estimate([{**r, "done": r["done"] or r["twin"] is not None} for r in runs])
    if seconds is None:
        print(f"estimate: none before data={data} is ingested (its size is not known yet)", flush=True)
    else:
        print(f"estimate: about {_hms(seconds['train'] + seconds['test'])} on this machine for the "
              f"{left} runs left, one at a time: {_hms(seconds['train'])} training (every epoch up "
              f"to trainer.max_epochs; early stopping cuts it), {_hms(seconds['test'])} testing "
              "(the rotation sweep and Grad-CAM included)"
              + "".join(f"\n  {m:60s} {_hms(t):>14s}" for m, t in seconds.get("by_model", {}).items()),
              flush=True)
    if plan_only:
        return 0
    for r in runs:
        if r["twin"] is not None:
            adopt_twin(r)
            print(f"reused {r['twin']} as {r['cfg'].run_dir}", flush=True)
    failed = 0
    for sweep in spec["sweeps"]:
        mine = [r for r in runs if r["sweep"] == sweep]
        if all(r["done"] or r["twin"] is not None for r in mine):  # no process to skip them in
            print(f"  {' '.join(sweep)}: all {len(mine)} runs done, not started", flush=True)
            continue
        cmd = [sys.executable, "-m", "mpo_lightning.train", "-m", *common, *sweep, f"fold={folds}", *extra]
        print("$", " ".join(cmd[1:]), flush=True)
        rc = subprocess.call(cmd, env={**os.environ, "PYTHONUNBUFFERED": "1"})  # progress as it happens
        if rc:
            print(f"sweep failed (exit {rc}): its failed folds show as missing", flush=True)
            failed += 1
    if figures:
        from .paper.figures import make

        make(outputs / experiment_name, outputs / "figures")
        print(f"figures: {outputs / 'figures'} (README.md lists them)", flush=True)
        return 1 if failed else 0
    cfg = runs[0]["cfg"]  # what the profile trains with, as the runs composed it
    if spec.get("baselines"):
        from .paper import baselines
        from .runs.config import datamodule

        dm = datamodule(cfg)  # the same data and cache as the CNN runs
        dm.prepare_data()
        baselines.run(outputs, experiment_name, fold_list, dm.cache_path)
    title = (f"{spec['title']}: {'QUICK' if quick else 'paper'} profile — {data} data, "
             + (f"preset {cfg.data.preset}, " if data == "synthetic" else "")
             + f"filters x {cfg.model_width:g}, {_precision(runs)}, at most "
             f"{_per_model(runs, lambda c: int(c.trainer.max_epochs))} epochs, "
             f"SGD lr {_per_model(runs, lambda c: float(c.optim.lr))}{_schedule(runs)}, "
             f"{len(fold_list)} folds{_validation(runs)}"
             + (": a smoke test of the whole pipeline, not the paper's protocol" if quick else ""))
    write_tables(outputs / experiment_name, table, outputs / experiment_name, title,
                 n_folds=len(fold_list))
    return 1 if failed else 0


def _per_model(runs: list[dict], value) -> str:
    """``value(cfg)`` of the first run, and of each model whose runs differ from it ("8
    (resnet20 16)"): the profile's per-model entries (``*_by_model``), as the runs resolved them."""
    first = value(runs[0]["cfg"])
    other = {r["cfg"].model.name: v for r in runs if (v := value(r["cfg"])) != first}
    others = ", ".join(f"{m} {v:g}" for m, v in other.items())
    return f"{first:g}" + (f" ({others})" if others else "")


def _schedule(runs: list[dict]) -> str:
    schedule = runs[0]["cfg"].optim.get("schedule", "constant")
    return f", {schedule}" if schedule != "constant" else ""


def _precision(runs: list[dict]) -> str:
    """The training precision, which this machine decides (``trainer.precision: auto``): the
    same profile trains in bf16 on one CPU and fp32 on another, and they give other numbers."""
    return f"precision {runs[0]['cfg'].trainer.precision}"


def _validation(runs: list[dict]) -> str:
    data = runs[0]["cfg"].data
    if data.get("val_split") == "none":
        return ", trained on every set but the test one (no validation)"
    if data.get("val_split") == "random":
        return f", validation a random {float(data.val_fraction):.0%} of the training scans"
    return ""

OPTIONS = [
    Option("table", help="the table to reproduce", choices=(*table_names(), "figures"), positional=True),
    Option("quick", False, "the quick profile (conf/experiment/quick.yaml)", bool),
    Option("outputs", Path("outputs"), "the folder of runs (or a ledger's)", Path),
    Option("data", "synthetic", "the data config (conf/data/)"),
    Option("data_root", None, "the dataset's folder, for data= other than synthetic"),
    Option("folds", "0..9", "folds: a..b, a,b or one"),
    Option("plan", False, "print the plan and the estimate, run nothing", bool),
]


def main(argv: list[str] | None = None) -> int:
    own, extra = split_overrides(sys.argv[1:] if argv is None else argv)
    args = parse_options(own, OPTIONS, "reproduce", __doc__)
    if args.data != "synthetic" and not args.data_root:
        raise ConfigError(f"data={args.data} needs data_root=DIR")
    return run(args.table, args.outputs, args.quick, args.data, args.data_root, args.folds, extra,
               args.plan)


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
