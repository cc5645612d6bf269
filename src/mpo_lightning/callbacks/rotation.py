"""Robustness to a horizontal rotation: test accuracy against the yaw angle (a circular shift
of the panorama), as a CSV and a plot."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import torch

from ..core.io import atomic_write_text
from ..viz.figures import publish, rotation_curves
from .report import Reports


class RotationRobustness(Reports):
    def __init__(self, step_deg: float = 30.0):
        self.step_deg = step_deg
        self.results: dict = {}

    def report(self) -> dict:
        return self.results

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        net = pl_module.net
        angles = np.arange(0.0, 360.0 + 1e-6, self.step_deg)
        width = trainer.datamodule.sensor.width
        shifts = np.rint(angles / 360.0 * width).astype(int) % width
        unique, slot = np.unique(shifts, return_inverse=True)  # 360 deg is 0 deg again
        correct = torch.zeros(len(unique), device=pl_module.device)
        total = torch.zeros((), device=pl_module.device)
        with torch.inference_mode(), trainer.precision_plugin.forward_context():
            for x, y in trainer.datamodule.test_dataloader():
                x, y = x.to(pl_module.device), y.to(pl_module.device)
                for i, shift in enumerate(unique.tolist()):
                    pred = net(torch.roll(x, shift, -1)).argmax(1)
                    correct[i] += (pred == y).sum()
                total += len(y)
        correct = trainer.strategy.reduce(correct, reduce_op="sum")[torch.as_tensor(slot)]
        total = trainer.strategy.reduce(total, reduce_op="sum")
        acc = (100.0 * correct / total.clamp_min(1)).cpu().numpy()
        self.results = {"rotation": {"angle": angles.tolist(), "accuracy": acc.tolist()}}
        if not trainer.is_global_zero:
            return
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["angle_deg", "accuracy"])
        w.writerows(zip(angles.round(3).tolist(), acc.round(4).tolist()))
        run_dir = Path(trainer.default_root_dir)
        atomic_write_text(run_dir / "rotation.csv", buf.getvalue())
        h = pl_module.hparams
        fig = rotation_curves({f"{h.model_name} ({h.modality})": (angles, acc)},
                              "accuracy vs. horizontal rotation")
        publish(trainer, "test/rotation", fig, run_dir / "figures" / "rotation.png")
