"""Leave-one-out fine-tuning of simulator models on a labels CSV of real scans, with and
without rehearsal (docs/real-data.md, "A few labelled scans"; issue 57)::

    python scripts/rehearsal_loo.py ckpt=DIR0/sim2real/model.ckpt,DIR1/sim2real/model.ckpt \\
        labels=../shared/real_places.csv mix=0,0.5 out=rehearsal_loo.json

For each model and each share of ``data.mix_synthetic``: the real training command, a Hydra
sweep over the CSV's scans (``data=labelled``: fold k tests its k-th scan, trained on the
others), head only (``freeze=features``), ``steps`` epochs of one batch at lr ``lr``. Prints
each held-out scan's zero-shot answer (predict's rows) and after fine-tuning (its fold's
metrics.json: right or wrong, p(true) = exp(-test loss) of its one test scan)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from mpo_lightning.api.model import load_model
from mpo_lightning.core.cli import Option, parse_options
from mpo_lightning.data.labels import read_scan_labels

OPTIONS = [
    Option("ckpt", None, "simulator models, comma-separated", list),
    Option("labels", "../shared/real_places.csv", "labels CSV of real scans", Path),
    Option("mix", ["0", "0.5", "0.75", "0.9"], "shares of data.mix_synthetic, comma-separated", list),
    Option("steps", 60, "fine-tuning epochs (one batch each on a few scans)", int),
    Option("lr", 1e-3, "learning rate of the head", float),
    Option("outputs", "outputs/rehearsal_loo", "where the runs go", Path),
    Option("out", None, "write the figures as JSON here", Path),
]


def fine_tune(ckpt: Path, labels: Path, mix: float, n: int, root: Path, steps: int, lr: float) -> list[dict]:
    """One sweep over the CSV's n scans; each fold's right/wrong and p(true) on its one scan."""
    subprocess.run([sys.executable, "-m", "mpo_lightning.train", "-m", f"fold={','.join(map(str, range(n)))}",
                    "data=labelled", f"data.labels={labels}", f"init_from='{ckpt}'", "freeze=features",
                    f"model_width={load_model(ckpt).hp['model_kwargs'].get('width', 1.0)}",
                    f"data.mix_synthetic={mix}", f"trainer.max_epochs={steps}", f"optim.lr={lr}",
                    f"paths.output_root={root}", "~callbacks.gradcam", "~callbacks.rotation"],
                   check=True, capture_output=True)
    out = []
    for k in range(n):
        m = json.loads((root / "default" / "vgg" / "depth" / f"fold={k}" / "metrics.json").read_text())
        out.append({"right": m["total"] == 100.0, "p_true": math.exp(-m["test_loss"])})
    return out


def main() -> None:
    args = parse_options(sys.argv[1:], OPTIONS, "rehearsal_loo", __doc__)
    args.labels, args.outputs = Path(args.labels), Path(args.outputs)
    items = read_scan_labels(args.labels)
    report = []
    for i, ckpt in enumerate(map(Path, args.ckpt)):
        zero = load_model(ckpt, precision="32").predict_many(labels=args.labels)
        entry = {"ckpt": str(ckpt), "scans": [str(it.shown) for it in items], "zero_shot": [
            {"right": r["correct"] == 1, "p_true": float(r[f"p_{r['label']}"])} for r in zero]}
        for mix in map(float, args.mix):
            entry[f"mix={mix:g}"] = fine_tune(ckpt.resolve(), args.labels.resolve(), mix, len(items),
                                              args.outputs / f"model{i}" / f"mix{mix:g}", args.steps, args.lr)
        report.append(entry)
        for name, runs in [(k, v) for k, v in entry.items() if k not in ("ckpt", "scans")]:
            right = sum(r["right"] for r in runs)
            print(f"{ckpt}  {name:10s} {right}/{len(runs)} (mean p(true) "
                  f"{sum(r['p_true'] for r in runs) / len(runs):.3f}): "
                  + ", ".join(f"{Path(s).name} {'right' if r['right'] else 'WRONG'} {r['p_true']:.2f}"
                              for s, r in zip(entry["scans"], runs)), flush=True)
    if args.out:
        args.out.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
