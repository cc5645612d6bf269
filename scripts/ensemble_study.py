"""Whether an ensemble of seeds or test-time augmentation raises the held-out world's accuracy
(never trained on; docs/sim-to-real.md, "Ensembles and test-time views")::

    python scripts/ensemble_study.py --ckpt DIR0/sim2real/model.ckpt --ckpt DIR1/sim2real/model.ckpt \\
        --ckpt DIR2/sim2real/model.ckpt --out ensemble_study.json

For each checkpoint: its held-out figures (``api.heldout.summarize``) alone and averaged over
test-time views (the scan, its mirror, and three turns of a quarter each: what a place is does
not depend on the heading); then the mean of the checkpoints' probabilities (an ensemble of
seeds, Lakshminarayanan et al. 2017), with and without the views, and the ensembles of every
subset of ``--size`` checkpoints."""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from mpo_lightning.api.heldout import heldout_inputs, summarize
from mpo_lightning.api.model import load_model

TURNS = (96, 192, 288)  # columns: a quarter, a half and three quarters of a turn


def probabilities(model, x: torch.Tensor, views: bool, batch: int = 256) -> np.ndarray:
    """(N, K) probabilities; ``views``: their mean over the scan, its mirror and its turns."""
    out = []
    for start in range(0, len(x), batch):
        b = x[start:start + batch].float()
        seen = [b, torch.flip(b, [-1]), *(torch.roll(b, k, -1) for k in TURNS)] if views else [b]
        out.append(np.mean([model.probabilities(v).numpy() for v in seen], 0))
    return np.concatenate(out)


def figures(p: np.ndarray, y: np.ndarray, names: list[str]) -> dict:
    s = summarize(p, y, names)
    return {k: s[k] for k in ("accuracy", "per_category", "mean_p_true", "wrong_confident", "ece")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ckpt", action="append", required=True, type=Path)
    parser.add_argument("--size", type=int, default=3, help="ensembles of every subset of this many")
    parser.add_argument("--cache-dir", default="data/cache")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()

    plain, viewed, result = [], [], {"members": []}
    for ckpt in tqdm(args.ckpt, desc="checkpoints"):
        model = load_model(ckpt, "32")
        x, y = heldout_inputs(model, "quick", 0, args.cache_dir)
        with torch.no_grad():
            plain.append(probabilities(model, x, False))
            viewed.append(probabilities(model, x, True))
        result["members"].append({"ckpt": str(ckpt), "plain": figures(plain[-1], y, model.classes),
                                  "views": figures(viewed[-1], y, model.classes)})
    names = model.classes
    result["ensemble"] = {"plain": figures(np.mean(plain, 0), y, names),
                          "views": figures(np.mean(viewed, 0), y, names)}
    size = min(args.size, len(plain))
    result["subsets"] = [{"members": list(c),
                          "accuracy": summarize(np.mean([plain[i] for i in c], 0), y, names)["accuracy"]}
                         for c in itertools.combinations(range(len(plain)), size)]
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    for i, m in enumerate(result["members"]):
        print(f"member {i}: {m['plain']['accuracy']:.2f} %, with views {m['views']['accuracy']:.2f} %")
    e = result["ensemble"]
    print(f"ensemble of {len(plain)}: {e['plain']['accuracy']:.2f} % (ECE {e['plain']['ece']:.3f}), "
          f"with views {e['views']['accuracy']:.2f} %")


if __name__ == "__main__":
    main()
