"""``python -m mpo_lightning.sim2real outputs=DIR [eval=CSV] [-- OVERRIDES]``: the
recommended simulator-only model of docs/sim-to-real.md (``conf/experiment/sim2real.yaml``),
trained from nothing on the embedded world, then scored on labelled real scans (default
``../shared/real_places.csv``) with the recommended ``predict`` options. Writes ``DIR/sim2real/model.ckpt``,
``DIR/sim2real/eval.csv`` (predict's CSV with ``label`` and ``correct``),
``DIR/sim2real/explain/`` (each labelled scan's Grad-CAM, ``<scan>.png`` and its data
``<scan>.json``), ``DIR/sim2real/heldout.json`` (the model on the held-out world, never trained
on: ``python -m mpo_lightning.heldout``'s figures) and ``DIR/sim2real/table.md``, and prints
the table. A finished training run is skipped (as ``train`` skips it), so running it again only
scores."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from .core.cli import Option, override, parse_options, run_tool, split_overrides
from .core.errors import ConfigError
from .core.io import atomic_write_text

DEFAULT_EVAL = Path("../shared/real_places.csv")  # beside the checkout, as the README lays it out
PROFILE = "sim2real"  # conf/experiment/sim2real.yaml
# how the recommended model is used on real scans (predict's options)
PRECISION = "32"  # predict's precision=: the table in fp32 on any CPU


def train_overrides(outputs: Path, extra: list[str]) -> list[str]:
    return [f"experiment={PROFILE}", f"experiment_name={PROFILE}", override("paths.output_root", outputs),
            *extra]

OPTIONS = [
    Option("outputs", kind=Path, help="where the run and its results go"),
    Option("eval", DEFAULT_EVAL, "labelled real scans: file,category[,sensor] (paths relative to it)", Path),
]


def main(argv: list[str] | None = None) -> int:
    own, extra = split_overrides(sys.argv[1:] if argv is None else argv)
    args = parse_options(own, OPTIONS, "sim2real", __doc__)
    if not args.eval.is_file():
        raise ConfigError(f"eval={args.eval}: no such labels CSV")
    from .data.labels import read_scan_labels

    read_scan_labels(args.eval, "eval")  # a bad row: refused before an hour of training
    from .runs.config import compose_train

    overrides = train_overrides(args.outputs, extra)
    cfg = compose_train(overrides)
    run_dir = Path(cfg.run_dir)
    cmd = [sys.executable, "-m", "mpo_lightning.train", *overrides]
    print("$", " ".join(cmd[1:]), flush=True)
    # unbuffered: the epochs' progress reaches a log file as it happens, not in 8 kB blocks
    if subprocess.call(cmd, env={**os.environ, "PYTHONUNBUFFERED": "1"}):
        print(f"training failed: see {run_dir / 'error.txt'}", file=sys.stderr)
        return 1
    out = args.outputs / PROFILE
    out.mkdir(parents=True, exist_ok=True)
    model = out / "model.ckpt"
    tmp = model.with_name(".model.ckpt.tmp")
    shutil.copyfile(run_dir / "checkpoints" / "best.ckpt", tmp)
    tmp.replace(model)
    from .api import load_model
    from .api.rows import score_lines, write_rows

    classifier = load_model(model, precision=PRECISION)
    rows = classifier.predict_many(labels=args.eval)
    write_rows(rows, out / "eval.csv")
    explained = explain_labelled(model, rows, args.eval, out / "explain")
    from .api.heldout import heldout_preset, score_heldout
    from .core.io import atomic_write_json

    # the proxy methods are chosen on, beside the real scans
    preset = heldout_preset(cfg.data.preset)
    heldout = {**score_heldout(classifier, preset, 0, cfg.paths.cache_dir), "preset": preset}
    atomic_write_json(out / "heldout.json", heldout)
    table = to_markdown(rows, args.eval, run_dir, score_lines(rows, classifier.classes), explained,
                        heldout)
    atomic_write_text(out / "table.md", table)
    print(table)
    return 0


def explain_labelled(model: Path, rows: list[dict], eval_csv: Path, folder: Path) -> list[Path]:
    """``explain``'s figure and its data (``<scan>.png``, ``<scan>.json``) for each labelled
    scan, on the sensor its row names, as predict scored it: what the model looked at, drawn
    again from the data alone (``explain data=``) where the checkpoint is not kept."""
    from .core.io import atomic_write_json
    from .data.labels import read_scan_labels
    from .explain import draw, figure_data, load

    sensors = {item.path: item.sensor for item in read_scan_labels(eval_csv)}
    loaded = load(str(model))  # once for every scan
    written = []
    for r in rows:
        if not r["label"]:
            continue
        data = figure_data(loaded, str(model), r["file"],
                           sensor=sensors.get(Path(r["file"]).resolve()) or "")
        data["ckpt"] = os.path.relpath(model, folder)  # the folder moves (into a ledger) with it
        png = folder / f"{Path(r['file']).name}.png"
        draw(data, png)
        atomic_write_json(png.with_suffix(".json"), data)
        written.append(png)
    return written


def to_markdown(rows: list[dict], eval_csv: Path, run_dir: Path, summary: list[str],
                explained: list[Path] = (), heldout: dict | None = None) -> str:
    """Each labelled scan's prediction with its Grad-CAM picture, then predict's summary
    (accuracy, mean p(true), confusion), the synthetic test accuracy of the same model and
    its accuracy on the held-out world."""
    import json

    m = json.loads((run_dir / "metrics.json").read_text())
    world = (f" Held-out world ({heldout['n']} scans, never trained on): {heldout['accuracy']:.2f} %, "
             f"{heldout['wrong_confident']} wrong answers above p 0.8 (`heldout.json`)." if heldout else "")
    lines = [f"### Sim-to-real: the `{PROFILE}` profile's model on `{eval_csv.name}`", "",
             f"Synthetic test accuracy (fold {m['fold']}): {m['total']:.2f} %. Predict options: "
             f"`precision={PRECISION}`.{world}", "",
             "| scan | true | predicted | p(true) | Grad-CAM |", "|---|---|---|---|---|"]
    # each picture relative to table.md, which lies beside its folder
    pictures = {p.name.removesuffix(".png"): f"{p.parent.name}/{p.name}" for p in explained}
    for r in rows:
        if r["label"]:
            name = Path(r["file"]).name
            picture = f"[{pictures[name]}]({pictures[name]})" if name in pictures else ""
            lines.append(f"| `{name}` | {r['label']} | {r['category']} | "
                         f"{float(r['p_' + r['label']]):.2f} | {picture} |")
    return "\n".join(lines + ["", "```", *summary, "```", ""])


def cli() -> None:
    run_tool(main)


if __name__ == "__main__":
    cli()
