"""Grad-CAM at the end of test (and every N validation epochs): examples per category, the
map averaged over correctly classified images per category, and a rotation figure. At test
it also writes the figures' data, ``gradcam.json`` beside ``metrics.json`` (``keep-results``
keeps it, and ``reproduce figures`` draws the paper's Grad-CAM figures from it with no
checkpoint): the per-category sums of the ReLU'd and signed maps at the layer's resolution
(pool5: 1 x 12), their counts and zero-evidence scores, and the maps of the middle scan of
each category rotated by 0/90/180/270 deg."""

from __future__ import annotations

from itertools import islice
from pathlib import Path

import lightning as L
import numpy as np
import torch

from ..core.io import atomic_write_json
from ..viz.figures import grid, publish
from ..viz.gradcam import (
    EPS,
    class_averages,
    class_maps,
    gradcam_layers,
    middle_examples,
    rotated_maps,
    spread_examples,
    to_json,
    upsampled,
)

FIGURE_DATA = "gradcam.json"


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
        labels = torch.cat([y for _, y in batches])
        wanted = spread_examples(labels, k, self.examples)
        # at the layer's resolution (upsampling is linear: averaged there, upsampled after)
        maps = class_maps(net, batches, k, self.layer, wanted, device, size=None)
        for key in ("relu", "signed"):  # every rank adds its share; rank zero draws
            maps[key] = {s: trainer.strategy.reduce(m, reduce_op="sum") for s, m in maps[key].items()}
        for key in ("counts", "zero_scores"):
            maps[key] = trainer.strategy.reduce(maps[key], reduce_op="sum")
        if not trainer.is_global_zero:
            return {}
        fixed = self._fixed_examples(net, trainer.datamodule, k, device) if stage == "test" else None
        run_dir = Path(trainer.default_root_dir)
        if fixed is not None:
            atomic_write_json(run_dir / FIGURE_DATA, {**to_json(maps, names, self.layer),
                                                      "examples": fixed["json"]})
        size = tuple(batches[0][0].shape[-2:])
        averages, signed_avg, summary = class_averages(upsampled(maps, size), names)
        examples = {c: [(x, pred, {s: _up(m, size) for s, m in m_.items()}) for x, pred, m_ in ex]
                    for c, ex in maps["examples"].items()}
        out_dir = run_dir / "figures"
        out_dir.mkdir(parents=True, exist_ok=True)
        for s in streams:
            suffix = "_" + s if s else ""
            np.save(out_dir / f"gradcam_average{suffix}.npy", averages[s].astype(np.float32))
            np.save(out_dir / f"gradcam_average_signed{suffix}.npy", signed_avg[s].astype(np.float32))
        atomic_write_json(out_dir / f"{stage}_gradcam_average.json", summary)
        self._draw(trainer, names, streams, averages, signed_avg, summary, examples, stage,
                   out_dir, fixed)
        return averages

    def _fixed_examples(self, net, datamodule, k: int, device) -> dict:
        """The middle test scan of each category (:func:`middle_examples` of the whole test
        split, whatever this rank's share: the same scans for every model of the fold) rolled
        by quarter turns, with their predictions and maps."""
        xs, ys = datamodule.tensors("test")
        picks = middle_examples(ys.cpu(), k)
        x = xs[torch.tensor([i for _, i in picks], device=xs.device)].float().to(device)
        shifts, pred, maps = rotated_maps(net, x, self.layer)
        entries = [{"class": c, "index": i, "shifts": shifts, "pred": pred[j].tolist(),
                    "scan_sum": float(x[j].double().sum()),
                    "relu": {s: m[j].cpu().tolist() for s, m in maps.items()}}
                   for j, (c, i) in enumerate(picks)]
        return {"json": entries, "x": x.cpu(), "pred": pred.cpu(), "maps": maps, "shifts": shifts}

    def _draw(self, trainer, names, streams, averages, signed, summary, examples, stage, out_dir,
              fixed):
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

        if self.rotations and fixed is not None:
            fig = _rotation_figure(names, streams, fixed, channel)
            publish(trainer, f"{tag}/rotation", fig, out_dir / f"{stage}_gradcam_rotation.png")


def _up(m: torch.Tensor, size) -> torch.Tensor:
    from ..viz.gradcam import upsample_circular

    return upsample_circular(m[None, None].float(), size)[0, 0]


def _rotation_figure(names, streams, fixed, channel):
    """The fixed examples rolled by quarter turns, each with the map of its predicted class."""
    x, pred, maps, shifts = fixed["x"], fixed["pred"], fixed["maps"], fixed["shifts"]
    rows = []
    for j, entry in enumerate(fixed["json"]):
        for s in streams:
            row = []
            for r, shift in enumerate(shifts):
                m = _up(maps[s][j, r].cpu(), x.shape[-2:]).numpy()
                pano = torch.roll(x[j], shift, -1)[min(channel[s], x.shape[1] - 1)].float().numpy()
                row.append((pano, m / (m.max() + EPS), f"{names[entry['class']]}{' ' + s if s else ''}"
                            f" -> {names[int(pred[j, r])]}"))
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
