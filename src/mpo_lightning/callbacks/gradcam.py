"""Grad-CAM at the end of test (and every N validation epochs): examples per category, the
map averaged over correctly classified images per category, and a rotation figure."""

from __future__ import annotations

from itertools import islice
from pathlib import Path

import lightning as L
import numpy as np
import torch

from ..core.io import atomic_write_json
from ..viz.figures import grid, publish
from ..viz.gradcam import EPS, class_averages, class_maps, gradcam, gradcam_layers, spread_examples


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
        batches = list(islice(loader, max_batches))
        if not batches:
            return {}
        wanted = spread_examples(torch.cat([y for _, y in batches]), k, self.examples)
        maps = class_maps(net, batches, k, self.layer, wanted, device)
        for key in ("relu", "signed"):  # every rank adds its share; rank zero draws
            maps[key] = {s: trainer.strategy.reduce(m, reduce_op="sum") for s, m in maps[key].items()}
        for key in ("counts", "zero_scores"):
            maps[key] = trainer.strategy.reduce(maps[key], reduce_op="sum")
        if not trainer.is_global_zero:
            return {}
        averages, signed_avg, summary = class_averages(maps, names)
        examples = maps["examples"]
        out_dir = Path(trainer.default_root_dir) / "figures"
        out_dir.mkdir(parents=True, exist_ok=True)
        for s in streams:
            suffix = "_" + s if s else ""
            np.save(out_dir / f"gradcam_average{suffix}.npy", averages[s].astype(np.float32))
            np.save(out_dir / f"gradcam_average_signed{suffix}.npy", signed_avg[s].astype(np.float32))
        atomic_write_json(out_dir / f"{stage}_gradcam_average.json", summary)
        self._draw(trainer, net, names, streams, averages, signed_avg, summary, examples, stage,
                   out_dir)
        return averages

    def _draw(self, trainer, net, names, streams, averages, signed, summary, examples, stage,
              out_dir):
        channel = {"": 0, "depth": 0, "reflectance": 1}
        tag = f"{stage}/gradcam"
        rows = []
        for c, name in enumerate(names):
            for s in streams:
                ref = examples[c][0][0] if examples[c] else None
                pano = (ref[min(channel[s], ref.shape[0] - 1)].numpy() if ref is not None
                        else np.zeros_like(averages[s][c]))
                label = f"{name}{' ' + s if s else ''}"
                rows.append([(pano, averages[s][c], f"{label}: {_caption(summary[name], s)}"),
                             (pano, signed[s][c], f"{label}: signed (red for, blue against)", True)])
        fig = grid(rows, col_titles=["Grad-CAM (ReLU, as the paper)", "signed: sum_k alpha_k A_k"],
                   suptitle="Grad-CAM averaged over correctly classified test images")
        publish(trainer, f"{tag}/average", fig, out_dir / f"{stage}_gradcam_average.png")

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
        fig = grid(rows, suptitle="Grad-CAM examples (true category -> predicted), far apart in "
                                  "the test split")
        publish(trainer, f"{tag}/examples", fig, out_dir / f"{stage}_gradcam_examples.png")

        if self.rotations:
            fig = self._rotation_figure(net, names, streams, examples, channel)
            publish(trainer, f"{tag}/rotation", fig, out_dir / f"{stage}_gradcam_rotation.png")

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


def _caption(entry: dict, stream: str) -> str:
    """What the panel shows; for a map that is zero everywhere, why."""
    if not entry["correct"]:
        return "no correct image"
    if entry["relu_max"][stream] > 1e-3:
        return f"mean of {entry['correct']} correct"
    why = (f"; with zero features its score is {entry['zero_evidence_score']:+.1f}, the highest: "
           "the biases choose it" if entry["zero_evidence_top"] else "")
    return f"zero: the evidence is negative everywhere{why} ({entry['correct']} correct)"
