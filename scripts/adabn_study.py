"""Whether batch norm re-estimated on unlabelled scans of an unseen place raises the held-out
world's accuracy (``predict adapt=bn``; docs/sim-to-real.md)::

    python scripts/adabn_study.py --ckpt M0 --ckpt M1 --ckpt M2 --out adabn_study.json

For each checkpoint: its held-out figures (``api.heldout.summarize``, seed 0) as trained, and
with batch norm re-estimated (:func:`~mpo_lightning.models.adapt.adapt_batchnorm`) on the
held-out world's seed 1 (other areas; their labels never read) at each ``--layers``; both seeds
sensed as ``--sensing`` says (heldout's ``randomize=``: another sensor, say) where given.
Evaluation only."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from mpo_lightning.api.heldout import heldout_inputs, summarize
from mpo_lightning.models.adapt import adapt_batchnorm
from mpo_lightning.models.inference import load_predictor


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", action="append", required=True, type=Path)
    ap.add_argument("--layers", default="none,1,2,conv", help="adapt_layers values (none: as trained)")
    ap.add_argument("--sensing", default=None,
                    help="how both seeds' scans are sensed: heldout's randomize= (YAML), "
                    "e.g. '{sensors: [vlp16]}'")
    ap.add_argument("--cache-dir", default="data/cache")
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    sensing = None if args.sensing is None else OmegaConf.to_container(OmegaConf.create(args.sensing))
    result = {"adapt_on": "the held-out world, seed 1 (quick: 1,200 scans, labels unread)",
              "scored_on": "the held-out world, seed 0", "sensing": sensing, "models": []}
    for ckpt in args.ckpt:
        as_trained, hp = load_predictor(ckpt, "32")
        x, y = heldout_inputs(hp, "quick", 0, args.cache_dir, randomize=sensing)
        unlabelled, _ = heldout_inputs(hp, "quick", 1, args.cache_dir, randomize=sensing)
        row = {"ckpt": str(ckpt)}
        for layers in args.layers.split(","):
            which = int(layers) if layers.isdigit() else layers
            def adapt(net, hp, w=which, scans=unlabelled):
                return adapt_batchnorm(net, scans, w)

            predict = as_trained if layers == "none" else load_predictor(ckpt, "32", adapt=adapt)[0]
            with torch.no_grad():
                p = np.concatenate([predict(x[i:i + 256].float()).numpy() for i in range(0, len(x), 256)])
            s = summarize(p, y, list(hp["class_names"]))
            row[layers] = {k: s[k] for k in ("accuracy", "per_category", "wrong_confident", "ece")}
            print(f"{ckpt}: adapt_layers={layers}: {s['accuracy']:.2f} %, {s['wrong_confident']} wrong "
                  f"above p 0.8, ECE {s['ece']:.3f}", flush=True)
        result["models"].append(row)
    for layers in args.layers.split(","):
        accs = [m[layers]["accuracy"] for m in result["models"]]
        result.setdefault("mean", {})[layers] = float(np.mean(accs))
        print(f"adapt_layers={layers}: mean {np.mean(accs):.2f} % ({' / '.join(f'{a:.2f}' for a in accs)})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
