"""Grad-CAM at the end of test (and every N validation epochs): examples per category, the
map averaged over correctly classified images per category, and a rotation figure."""

from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np
import torch

from ..viz.figures import grid, log_figure, save
from ..viz.gradcam import gradcam, gradcam_layers

EPS = 1e-8


class GradCAM(L.Callback):
    def __init__(self, layer: str = "pool5", examples: int = 2, every_n_val_epochs: int = 0,
                 rotations: bool = True, max_val_batches: int = 4):
        self.layer, self.examples, self.every = layer, examples, every_n_val_epochs
        self.rotations, self.max_val_batches = rotations, max_val_batches

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        self.run(trainer, pl_module, trainer.datamodule.test_dataloader(), "test")

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        if (self.every and not trainer.sanity_checking
                and (trainer.current_epoch + 1) % self.every == 0):
            self.run(trainer, pl_module, trainer.datamodule.val_dataloader(), "val",
                     self.max_val_batches)

    def run(self, trainer, pl_module, loader, stage: str, max_batches: int | None = None) -> dict:
        net = getattr(pl_module.net, "_orig_mod", pl_module.net)  # never the compiled module
        names = pl_module.class_names
        k, device = len(names), pl_module.device
        streams = list(gradcam_layers(net, self.layer))
        sums = counts = None
        examples: dict[int, list] = {c: [] for c in range(k)}
        for i, (x, y) in enumerate(loader):
            if max_batches is not None and i >= max_batches:
                break
            x, y = x.to(device), y.to(device)
            maps = gradcam(net, x, y, self.layer)  # w.r.t. the true class
            with torch.inference_mode():
                pred = net(x.float()).argmax(1)
            if sums is None:
                sums = {s: torch.zeros(k, *x.shape[-2:], device=device) for s in streams}
                counts = torch.zeros(k, device=device)
            ok = pred == y
            for s in streams:
                sums[s].index_add_(0, y[ok], maps[s][ok])
            counts += torch.bincount(y[ok], minlength=k).float()
            for c in range(k):  # a few examples per category: a loop over classes, not samples
                need = self.examples - len(examples[c])
                if need > 0:
                    idx = torch.nonzero(y == c).flatten()[:need]
                    examples[c] += [(x[j].cpu(), int(pred[j]), {s: maps[s][j].cpu() for s in streams})
                                    for j in idx.tolist()]
        if sums is None:
            return {}
        for s in streams:  # every rank adds its share; rank zero draws
            sums[s] = trainer.strategy.reduce(sums[s], reduce_op="sum")
        counts = trainer.strategy.reduce(counts, reduce_op="sum")
        if not trainer.is_global_zero:
            return {}
        averages = {s: (sums[s] / counts.clamp_min(1)[:, None, None]).cpu().numpy() for s in streams}
        scale = max(float(a.max()) for a in averages.values()) + EPS  # one scale for all maps
        averages = {s: a / scale for s, a in averages.items()}
        out_dir = Path(trainer.default_root_dir) / "figures"
        out_dir.mkdir(parents=True, exist_ok=True)
        for s, a in averages.items():
            np.save(out_dir / f"gradcam_average{'_' + s if s else ''}.npy", a.astype(np.float32))
        self._draw(trainer, net, names, streams, averages, examples, counts, stage, out_dir)
        return averages

    def _draw(self, trainer, net, names, streams, averages, examples, counts, stage, out_dir):
        channel = {"": 0, "depth": 0, "reflectance": 1}
        tag = f"{stage}/gradcam"
        mean_input = {}
        for c, ex in examples.items():
            if ex:
                mean_input[c] = ex[0][0]
        rows = []
        for c, name in enumerate(names):
            for s in streams:
                ref = mean_input.get(c)
                pano = (ref[min(channel[s], ref.shape[0] - 1)].numpy() if ref is not None
                        else np.zeros_like(averages[s][c]))
                rows.append([(pano, averages[s][c],
                              f"{name}{' ' + s if s else ''}: mean of {int(counts[c])} correct")])
        fig = grid(rows, suptitle="Grad-CAM averaged over correctly classified test images")
        log_figure(trainer, f"{tag}/average", fig)
        save(fig, out_dir / f"{stage}_gradcam_average.png")

        rows = []
        for c, name in enumerate(names):
            for s in streams:
                row = []
                for x, pred, maps in examples[c]:
                    m = maps[s].numpy()
                    row.append((x[min(channel[s], x.shape[0] - 1)].numpy(), m / (m.max() + EPS),
                                f"{name}{' ' + s if s else ''} -> {names[pred]}"))
                if row:
                    rows.append(row)
        fig = grid(rows, suptitle="Grad-CAM examples (true category -> predicted)")
        log_figure(trainer, f"{tag}/examples", fig)
        save(fig, out_dir / f"{stage}_gradcam_examples.png")

        if self.rotations:
            fig = self._rotation_figure(net, names, streams, examples, channel)
            log_figure(trainer, f"{tag}/rotation", fig)
            save(fig, out_dir / f"{stage}_gradcam_rotation.png")

    def _rotation_figure(self, net, names, streams, examples, channel):
        device = next(net.parameters()).device
        firsts = [(c, ex[0][0]) for c, ex in examples.items() if ex]
        x = torch.stack([f[1] for f in firsts]).to(device)
        w = x.shape[-1]
        shifts = [0, w // 4, w // 2, 3 * w // 4]
        rolled = torch.cat([torch.roll(x, s, -1) for s in shifts])
        with torch.inference_mode():
            pred = net(rolled.float()).argmax(1)
        maps = gradcam(net, rolled, pred, self.layer)
        rows = []
        for i, (c, _) in enumerate(firsts):
            for s in streams:
                row = []
                for r in range(len(shifts)):
                    j = r * len(firsts) + i
                    m = maps[s][j].cpu().numpy()
                    row.append((rolled[j, min(channel[s], x.shape[1] - 1)].cpu().numpy(),
                                m / (m.max() + EPS), f"{names[c]}{' ' + s if s else ''} -> "
                                f"{names[int(pred[j])]}"))
                rows.append(row)
        return grid(rows, col_titles=["0 deg", "90 deg", "180 deg", "270 deg"],
                    suptitle="Grad-CAM of rotated inputs")
