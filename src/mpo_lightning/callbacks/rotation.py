"""Robustness to a horizontal rotation: test accuracy against the yaw angle (a circular shift
of the panorama), into ``metrics.json`` (the figures' data: ``reproduce figures`` draws the
paper's rotation figure from it), ``rotation.csv`` and a plot."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import torch

from ..core.io import atomic_write_text
from ..models.shifts import shifted_outputs, sweep_order
from ..viz.figures import publish, rotation_curves
from .report import Reports

POOL5_PERIOD = 30.0  # deg: one column of pool5 (384 columns / 32)


def shift_correct(net: torch.nn.Module, x: torch.Tensor, y: torch.Tensor,
                  shifts: list[int]) -> torch.Tensor:
    """The number of scans of ``(x, y)`` classified correctly after each circular shift of the
    columns, each trunk run as few times as exactness allows
    (:func:`~mpo_lightning.models.shifts.shifted_outputs`: once per residue modulo 32 for a
    circular VGG, and for each member of a member fusion its own way)."""
    correct = torch.zeros(len(shifts), device=y.device)
    out = shifted_outputs(net, x)
    for i in sweep_order(shifts):
        correct[i] = (out(shifts[i]).argmax(1) == y).sum()
    return correct


def rotation_shifts(step_deg: float, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The angles of one turn at ``step_deg`` (360 included, as 0 again), the distinct column
    shifts they round to, and each angle's index into those."""
    angles = np.arange(0.0, 360.0 + 1e-6, step_deg)
    shifts = np.rint(angles / 360.0 * width).astype(int) % width
    unique, slot = np.unique(shifts, return_inverse=True)
    return angles, unique, slot


def periodicity(angle, accuracy, period: float = POOL5_PERIOD) -> dict[str, float]:
    """How far the accuracy against rotation repeats every ``period`` (one turn, evenly
    sampled, 360 deg not repeated): its mean over the turn's periods at each phase is the
    periodic part. ``share``: the periodic part's share of the curve's variance (1: it only
    ripples); ``ripple_pp``: the periodic part's peak to peak; ``off_pp``: the largest
    departure from it. With HCC and RWMP a shift by one pool5 column (32 columns, 30 deg)
    moves pool5 around the circle and leaves the row-wise maxima unchanged, so the curve must
    repeat every 30 deg exactly; without HCC the seam moves with the scene, and without RWMP
    fc1 sees where things are."""
    angle, accuracy = np.asarray(angle, float), np.asarray(accuracy, float)
    acc = accuracy[angle < 360.0]
    periods = int(round(360.0 / period))
    if len(acc) % periods:
        raise ValueError(f"{len(acc)} angles do not divide into {periods} periods of {period:g} deg")
    periodic = np.tile(acc.reshape(periods, -1).mean(0), periods)
    var = float(acc.var())
    return {"share": float(periodic.var()) / var if var > 0 else 1.0,
            "ripple_pp": float(np.ptp(periodic)), "off_pp": float(np.abs(acc - periodic).max())}


class RotationRobustness(Reports):
    """``step_deg``: 30 by default (13 angles); the profiles that draw the paper's figures
    (quick, paper) take 3.75 (96 angles, eight per ripple of pool5's 12 columns). The sweep
    runs on the tested weights with batch norm folded in (``prepare_for_inference``: the same
    function, about twice as fast), in the test's precision; under bf16 the folding rounds
    differently, so a borderline scan can flip and the 0 deg point differ from the test's
    accuracy by a scan."""

    def __init__(self, step_deg: float = 30.0):
        self.step_deg = step_deg
        self.results: dict = {}

    def report(self) -> dict:
        return self.results

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        from ..models.inference import prepare_for_inference

        net = prepare_for_inference(getattr(pl_module.net, "_orig_mod", pl_module.net))
        angles, unique, slot = rotation_shifts(self.step_deg, trainer.datamodule.sensor.width)
        correct = torch.zeros(len(unique), device=pl_module.device)
        total = torch.zeros((), device=pl_module.device)
        with torch.inference_mode(), trainer.precision_plugin.forward_context():
            for x, y in trainer.datamodule.test_dataloader():
                x = x.to(pl_module.device).float().contiguous(memory_format=torch.channels_last)
                y = y.to(pl_module.device)
                correct += shift_correct(net, x, y, unique.tolist())
                total += len(y)
        correct = trainer.strategy.reduce(correct, reduce_op="sum")[torch.as_tensor(slot)]
        total = trainer.strategy.reduce(total, reduce_op="sum")
        acc = (100.0 * correct / total.clamp_min(1)).cpu().numpy()
        self.results = {"rotation": {"angle": angles.tolist(), "accuracy": acc.tolist()}}
        if (len(angles) - 1) % 12 == 0 and len(angles) > 13:  # whole 30 deg periods, several angles each
            self.results["rotation"]["periodic_30deg"] = periodicity(angles, acc)
        if not trainer.is_global_zero:
            return
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["angle_deg", "accuracy"])
        w.writerows(zip(angles.round(3).tolist(), acc.round(4).tolist()))
        run_dir = Path(trainer.default_root_dir)
        atomic_write_text(run_dir / "rotation.csv", buf.getvalue())
        h = pl_module.hparams
        fig = rotation_curves({f"{h.model_name} ({h.modality})": (angles, acc)},
                              "accuracy vs. horizontal rotation")
        publish(trainer, "test/rotation", fig, run_dir / "figures" / "rotation.png")
