"""How sure a fold's AUROC of the gate is, and what the folds say together (docs/models.md)::

    python scripts/gate_pooled.py --runs OUT/table3_quick/adaptive_fusion/both --out pooled.json

For each fold's adaptive fusion run (its ``metrics.json`` and ``checkpoints/best.ckpt``) it scores
the run's test scans again, checks the AUROC of w_r against the one the run recorded, and keeps
the scans where exactly one member is right. Then, per fold, a bootstrap interval of that AUROC
(the fold's scans resampled); the AUROC of all folds' scans pooled, and over all folds' pairs
within their own fold (each fold's AUROC weighted by its pairs). Evaluation only: it chooses
nothing."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from mpo_lightning.callbacks.gate import gate_auroc
from mpo_lightning.models.inference import load_model
from mpo_lightning.runs.config import datamodule


def auroc(w: np.ndarray, positive: np.ndarray) -> float | None:
    """torchmetrics' AUROC of ``w`` for ``positive``; None where one side is empty."""
    from torchmetrics.functional.classification import binary_auroc

    if positive.all() or not positive.any():
        return None
    return float(binary_auroc(torch.from_numpy(w).double(), torch.from_numpy(positive).long()))


def fold_scans(run: Path) -> tuple[dict, np.ndarray, np.ndarray]:
    """The run's recorded gate diagnosis, and w_r and "reflectance right" on its test scans
    where exactly one member is right."""
    metrics = json.loads((run / "metrics.json").read_text())
    cfg = OmegaConf.create(metrics["config"])
    dm = datamodule(cfg)
    dm.prepare_data()
    dm.setup("test")
    x, y = dm.tensors("test")
    net, _ = load_model(run / "checkpoints" / "best.ckpt", False)
    net.eval()
    w_r, pd, pr = [], [], []
    with torch.no_grad():
        for start in range(0, len(x), 256):
            net(x[start:start + 256].float())
            w_r.append(net.last_weights[:, 1].clone())
            pd.append(net.last_probs[0].clone())
            pr.append(net.last_probs[1].clone())
    w_r, pd, pr = torch.cat(w_r), torch.cat(pd), torch.cat(pr)
    recorded = metrics["gate"]["test"]["auroc_w_reflectance"]
    again = gate_auroc(w_r, pd, pr, y)
    if (recorded is None) != (again is None) or (again is not None and abs(again - recorded) > 1e-4):
        raise SystemExit(f"{run}: the test scans scored again give an AUROC of {again}, "
                         f"the run recorded {recorded}")
    d, r = pd.argmax(1) == y, pr.argmax(1) == y
    one = (d ^ r).numpy()
    return metrics["gate"]["test"], w_r.numpy()[one], r.numpy()[one]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", required=True, type=Path, help="the folder of the fold=K runs")
    ap.add_argument("--draws", type=int, default=2000)
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    folds, pooled_w, pooled_r = {}, [], []
    for run in sorted(args.runs.glob("fold=*"), key=lambda p: int(p.name.split("=")[1])):
        _, w, r = fold_scans(run)
        pooled_w.append(w)
        pooled_r.append(r)
        draws = [auroc(w[i], r[i]) for i in (rng.integers(0, len(w), len(w)) for _ in range(args.draws))]
        draws = [a for a in draws if a is not None]
        folds[run.name] = {"scans": int(len(w)), "reflectance_right": int(r.sum()), "auroc": auroc(w, r),
                           "interval_90": ([float(np.quantile(draws, q)) for q in (0.05, 0.95)]
                                           if draws and auroc(w, r) is not None else None)}
        f = folds[run.name]
        print(f"{run.name}: {f['scans']} scans ({f['reflectance_right']} reflectance right), "
              f"AUROC {f['auroc']}, 90 % interval {f['interval_90']}", flush=True)
    w, r = np.concatenate(pooled_w), np.concatenate(pooled_r)
    # within folds: every fold's pairs (a scan only reflectance gets right, one only depth gets)
    # counted once, so no fold's gate is compared with another's
    pairs = [(f["auroc"], f["reflectance_right"] * (f["scans"] - f["reflectance_right"]))
             for f in folds.values() if f["auroc"] is not None]
    within = sum(a * n for a, n in pairs) / sum(n for _, n in pairs)
    result = {"runs": str(args.runs), "folds": folds,
              "pooled": {"scans": int(len(w)), "reflectance_right": int(r.sum()), "auroc": auroc(w, r),
                         "pairs_within_folds": int(sum(n for _, n in pairs)), "auroc_within_folds": within}}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"pooled: {len(w)} scans ({int(r.sum())} reflectance right), "
          f"AUROC {result['pooled']['auroc']:.3f}; within folds "
          f"({result['pooled']['pairs_within_folds']} pairs) {within:.3f}")


if __name__ == "__main__":
    main()
