"""Which out-of-distribution score, and what each ``abstain=`` threshold keeps, measured on the
held-out world (never trained on; docs/sim-to-real.md, "On the held-out world")::

    python scripts/ood_study.py --ckpt DIR0/sim2real/model.ckpt --ckpt DIR1/sim2real/model.ckpt \\
        --out ood_study.json

For each checkpoint: the AUROC with which each score tells the wrong answers from the right
ones (normalised entropy, 1 - max p, 1 - max p at temperature 2 and 4, the energy of the
logits), and for each threshold of predict's ``ood`` (the normalised entropy) the share of
right answers kept, of wrong ones abstained on, the accuracy of what is answered and the wrong
answers left above p 0.8."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from mpo_lightning.api.heldout import heldout_inputs
from mpo_lightning.api.model import load_model
from mpo_lightning.models.inference import forward, prepare_for_inference
from mpo_lightning.models.inference import load_model as load_network
from mpo_lightning.viz.timeline import ood_score

THRESHOLDS = (0.1, 0.2, 0.3, 0.4, 0.5, 1.0)


def auroc(score: np.ndarray, positive: np.ndarray) -> float:
    """P(score of a positive > score of a negative), ties half (the Mann-Whitney statistic)."""
    order = np.argsort(score, kind="stable")
    ranks = np.empty(len(score))
    ranks[order] = np.arange(1, len(score) + 1)
    for value in np.unique(score):  # ties share their mean rank
        tied = score == value
        ranks[tied] = ranks[tied].mean()
    n1, n0 = int(positive.sum()), int((~positive).sum())
    return float((ranks[positive].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def softmax(z: np.ndarray, t: float = 1.0) -> np.ndarray:
    e = np.exp((z - z.max(1, keepdims=True)) / t)
    return e / e.sum(1, keepdims=True)


def study(ckpt: str, preset: str, seed: int) -> dict:
    x, y = heldout_inputs(load_model(ckpt, "32"), preset, seed)
    net, _ = load_network(ckpt)
    net = prepare_for_inference(net)
    with torch.inference_mode():
        z = torch.cat([forward(net, x[i:i + 256].float()) for i in range(0, len(x), 256)])
    z = z.numpy().astype(np.float64)
    p = softmax(z)
    wrong, top, ood = p.argmax(1) != y, p.max(1), ood_score(p)
    scores = {"normalised_entropy": ood, "1-max_p": 1 - top,
              "1-max_p_T2": 1 - softmax(z, 2.0).max(1), "1-max_p_T4": 1 - softmax(z, 4.0).max(1),
              "energy": -(np.log(np.exp(z - z.max(1, keepdims=True)).sum(1)) + z.max(1))}
    thresholds = {}
    for t in THRESHOLDS:
        answered = ood <= t
        thresholds[str(t)] = {
            "right_kept": round(float((answered & ~wrong).sum() / (~wrong).sum()), 3),
            "wrong_abstained": round(float((~answered & wrong).sum() / max(wrong.sum(), 1)), 3),
            "answered_accuracy": round(100 * float((answered & ~wrong).sum() / max(answered.sum(), 1)), 1),
            "wrong_answered_above_0.8": int((answered & wrong & (top > 0.8)).sum())}
    return {"ckpt": ckpt, "n": int(len(y)), "accuracy": round(100 * float((~wrong).mean()), 2),
            "auroc_wrong": {k: round(auroc(v, wrong), 3) for k, v in scores.items()},
            "wrong_above_0.95": int((wrong & (top > 0.95)).sum()), "abstain": thresholds}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", action="append", required=True)
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--seed", type=int, default=0, help="the held-out world's seed")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    results = []
    for ckpt in args.ckpt:
        results.append(study(ckpt, args.preset, args.seed))
        print(json.dumps({k: v for k, v in results[-1].items() if k != "abstain"}), flush=True)
    args.out.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
