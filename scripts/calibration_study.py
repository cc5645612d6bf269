"""Two confidence remedies measured on the held-out world (never trained on; issue 57), beside
predict's ``ood`` (the normalised entropy)::

    python scripts/calibration_study.py ckpt=DIR0/sim2real/model.ckpt,DIR1/sim2real/model.ckpt \\
        out=calibration_study.json

For each checkpoint:

- **Mahalanobis** (Lee et al. 2018): fc1's features of the model's own training scans (its
  checkpoint's data and fold), one mean per category and one shared covariance (shrunk
  towards its diagonal); a scan's score is its distance to the nearest mean. AUROC for the
  held-out world's wrong answers, beside the entropy's, and the score of each shared real
  scan as a percentile of the held-out world's.
- **Temperature scaling** (Guo et al. 2017), fitted on the fold's test scans of the embedded
  world (never trained on; a world the held-out one is not): the expected calibration error
  (15 bins) on the held-out world at T = 1 and at the fitted T, and its mean confidence
  against its accuracy; and fitted on the held-out world's other areas (its seed 1), scored on
  seed 0's: what a calibration world apart from training gives."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

from mpo_lightning.api.heldout import calibration_error, heldout_inputs
from mpo_lightning.api.model import load_model
from mpo_lightning.core.cli import Option, parse_options
from mpo_lightning.data.datamodule import MPODataModule
from mpo_lightning.data.inputs import read_input
from mpo_lightning.data.labels import read_scan_labels
from mpo_lightning.data.sensors import make_sensor
from mpo_lightning.models.inference import load_model as load_network
from mpo_lightning.viz.timeline import ood_score

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ood_study import auroc, softmax  # noqa: E402  (the same AUROC as the OOD study's)

OPTIONS = [
    Option("ckpt", None, "checkpoints, comma-separated", list),
    Option("labels", "../shared/real_places.csv", "labelled real scans to place on the scores"),
    Option("shrink", 0.1, "covariance shrinkage towards its diagonal", float),
    Option("out", None, "write the figures as JSON here"),
]


@torch.inference_mode()
def logits_and_features(net, x: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """The logits and fc1's output of every scan, 256 at a time, in eval mode."""
    seen = {}
    hook = net.fc1.register_forward_hook(lambda m, i, o: seen.update(f=o))
    z, f = [], []
    try:
        for i in range(0, len(x), 256):
            z.append(net(x[i:i + 256].float()))
            f.append(seen["f"])
    finally:
        hook.remove()
    return torch.cat(z).double().numpy(), torch.cat(f).double().numpy()


def fold_scans(ckpt: str, split: str) -> tuple[torch.Tensor, np.ndarray]:
    """The checkpoint's own data module (its data and fold), one split."""
    data = dict(torch.load(ckpt, map_location="cpu", weights_only=False)["datamodule_hyper_parameters"])
    dm = MPODataModule(**{**data, "on_device": False})
    dm.prepare_data()
    dm.setup("test")
    x, y = dm.tensors(split)
    return x, y.numpy()


def mahalanobis(train_f: np.ndarray, train_y: np.ndarray, shrink: float):
    """The distance to the nearest category mean under the shared covariance."""
    means = np.stack([train_f[train_y == c].mean(0) for c in range(6)])
    centred = train_f - means[train_y]
    cov = centred.T @ centred / len(centred)
    cov = (1 - shrink) * cov + shrink * np.diag(np.diag(cov)) + 1e-6 * np.eye(len(cov))
    inv = np.linalg.inv(cov)

    def score(f: np.ndarray) -> np.ndarray:
        d = f[:, None, :] - means[None]
        return np.einsum("ncd,de,nce->nc", d, inv, d).min(1)

    return score


def fit_temperature(z: np.ndarray, y: np.ndarray) -> float:
    """The temperature that minimises the negative log-likelihood (a grid, then refined)."""
    def nll(t):
        return -np.log(softmax(z, t)[np.arange(len(y)), y] + 1e-12).mean()

    grid = np.exp(np.linspace(np.log(0.25), np.log(8.0), 161))
    return float(grid[np.argmin([nll(t) for t in grid])])


def ece(p: np.ndarray, y: np.ndarray) -> float:
    return calibration_error(p.max(1), p.argmax(1) == y)  # heldout's, 15 bins


def study(ckpt: str, labels: Path, shrink: float) -> dict:
    model = load_model(ckpt, "32")
    net, hp = load_network(ckpt)
    net.eval()
    train_x, train_y = fold_scans(ckpt, "train")
    test_x, test_y = fold_scans(ckpt, "test")
    held_x, held_y = heldout_inputs(model)
    _, train_f = logits_and_features(net, train_x)
    test_z, _ = logits_and_features(net, test_x)
    held_z, held_f = logits_and_features(net, held_x)
    score = mahalanobis(train_f, train_y, shrink)
    p = softmax(held_z)
    wrong = p.argmax(1) != held_y
    held_m = score(held_f)
    items = read_scan_labels(labels)
    real_x = torch.stack([read_input(i.shown, hp, make_sensor(i.sensor) if i.sensor else None)
                          for i in items])
    real_z, real_f = logits_and_features(net, real_x)
    real_m, real_ood = score(real_f), ood_score(softmax(real_z))
    t = fit_temperature(test_z, test_y)
    pt = softmax(held_z, t)
    other_x, other_y = heldout_inputs(model, seed=1)  # the held-out world's other areas
    t_other = fit_temperature(logits_and_features(net, other_x)[0], other_y)
    po = softmax(held_z, t_other)
    return {
        "ckpt": ckpt, "n_train": int(len(train_y)), "n_heldout": int(len(held_y)),
        "auroc_wrong": {"normalised_entropy": round(auroc(ood_score(p), wrong), 3),
                        "mahalanobis": round(auroc(held_m, wrong), 3)},
        "real": [{"scan": str(i.shown), "category": i.category,
                  "right": bool(hp["class_names"][int(real_z[k].argmax())] == i.category),
                  "mahalanobis_percentile": round(float((held_m < real_m[k]).mean() * 100), 1),
                  "ood_percentile": round(float((ood_score(p) < real_ood[k]).mean() * 100), 1)}
                 for k, i in enumerate(items)],
        "temperature": {"embedded_test": round(t, 3), "heldout_seed1": round(t_other, 3)},
        "ece": {"T=1": round(ece(p, held_y), 4), "embedded_test": round(ece(pt, held_y), 4),
                "heldout_seed1": round(ece(po, held_y), 4)},
        "mean_confidence": {"T=1": round(float(p.max(1).mean()), 3),
                            "embedded_test": round(float(pt.max(1).mean()), 3),
                            "heldout_seed1": round(float(po.max(1).mean()), 3)},
        "accuracy": round(100 * float((~wrong).mean()), 2),
    }


def main() -> None:
    args = parse_options(sys.argv[1:], OPTIONS, "calibration_study", __doc__)
    results = []
    for ckpt in args.ckpt:
        results.append(study(ckpt, Path(args.labels), args.shrink))
        print(json.dumps(results[-1]), flush=True)
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
