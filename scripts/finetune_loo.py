"""Leave-one-out fine-tuning of a simulator model on a handful of labelled real scans
(issue 38): for each scan of a labels CSV, the model's head (``freeze=features``) is trained
with Lightning on the other scans (each in random flips and circular shifts, 8 views a batch),
then the held-out scan is predicted. Prints each held-out scan before and after, and the
training scans' fit. Usage:

    python scripts/finetune_loo.py CKPT [LABELS_CSV] [--steps 60] [--lr 1e-3]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import lightning as L
import torch
from torch.utils.data import DataLoader, TensorDataset

from mpo_lightning.data.augment import random_flip_shift
from mpo_lightning.data.inputs import read_input
from mpo_lightning.data.labels import read_scan_labels
from mpo_lightning.data.sensors import make_sensor
from mpo_lightning.models.inference import load_model
from mpo_lightning.models.module import PlaceClassifier


class Views(torch.utils.data.IterableDataset):
    """Endless batches of ``views`` random flips and shifts of every training scan."""

    def __init__(self, x: torch.Tensor, y: torch.Tensor, views: int, seed: int):
        self.x, self.y, self.views = x, y, views
        self.g = torch.Generator().manual_seed(seed)

    def __iter__(self):
        while True:
            x = self.x.repeat(self.views, 1, 1, 1)
            yield random_flip_shift(x, 0.5, True, self.g), self.y.repeat(self.views)


def probs(net, x):
    net.eval()
    with torch.no_grad():
        return net(x).softmax(-1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ckpt")
    ap.add_argument("labels", nargs="?", default="../shared/real_places.csv")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--lr", type=float, default=1e-3)
    args = ap.parse_args()
    items = read_scan_labels(args.labels)
    base, hp = load_model(args.ckpt)
    names = list(hp["class_names"])
    x = torch.stack([read_input(i.shown, hp, make_sensor(i.sensor) if i.sensor else None) for i in items]).float()
    y = torch.tensor([names.index(i.category) for i in items])
    before = probs(base, x)
    print(f"{'held out':34s} {'true':12s} {'before':>22s} {'after':>22s}  train fit")
    right = 0
    for k, item in enumerate(items):
        rest = [j for j in range(len(items)) if j != k]
        net, _ = load_model(args.ckpt)
        module = PlaceClassifier(net, lr=args.lr, momentum=0.9, weight_decay=5e-4, class_names=names,
                                 model_name=hp["model_name"], freeze="features")
        L.seed_everything(k, verbose=False)
        trainer = L.Trainer(max_steps=args.steps, logger=False, enable_checkpointing=False,
                            enable_progress_bar=False, enable_model_summary=False, accelerator="cpu",
                            precision="32-true")
        trainer.fit(module, DataLoader(Views(x[rest], y[rest], 8, k), batch_size=None))
        after = probs(module.net, x)
        fit = (after[rest].argmax(1) == y[rest]).float().mean().item()
        b, a = before[k], after[k]
        right += int(a.argmax() == y[k])
        print(f"{Path(item.shown).name:34s} {item.category:12s} "
              f"{names[b.argmax()]:>12s} ({b[y[k]]:.2f})  {names[a.argmax()]:>12s} ({a[y[k]]:.2f})  {fit:.0%}")
    print(f"held out right: {right}/{len(items)} after fine-tuning; "
          f"{int((before.argmax(1) == y).sum())}/{len(items)} before")


if __name__ == "__main__":
    main()
