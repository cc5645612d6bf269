"""The adaptive fusion's gate: its mean weights (w_depth, w_reflectance) per true category,
over validation (each epoch) and test, to TensorBoard and ``metrics.json``."""

from __future__ import annotations

import torch

from ..models.registry import model_spec
from .report import Reports


class GateWeights(Reports):
    def __init__(self):
        self.results: dict = {}
        self.active = False

    def setup(self, trainer, pl_module, stage: str) -> None:
        # only models whose spec says their forward leaves the gate's weights behind
        self.active = model_spec(pl_module.hparams.model_name).gate_weights

    def _start(self, pl_module) -> None:
        k = len(pl_module.class_names)
        self.sums = torch.zeros(k, 2, device=pl_module.device)
        self.counts = torch.zeros(k, device=pl_module.device)

    def on_validation_epoch_start(self, trainer, pl_module) -> None:
        self._start(pl_module)

    def on_test_epoch_start(self, trainer, pl_module) -> None:
        self._start(pl_module)

    def _add(self, pl_module, batch) -> None:
        if self.active:
            net = getattr(pl_module.net, "_orig_mod", pl_module.net)
            y = batch[1]
            self.sums.index_add_(0, y, net.last_weights.to(self.sums))
            self.counts += torch.bincount(y, minlength=len(self.counts)).to(self.counts)

    def on_validation_batch_end(self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0):
        self._add(pl_module, batch)

    def on_test_batch_end(self, trainer, pl_module, outputs, batch, batch_idx, dataloader_idx=0):
        self._add(pl_module, batch)

    def _epoch_end(self, trainer, pl_module, stage: str) -> None:
        if not self.active:
            return
        sums = trainer.strategy.reduce(self.sums, reduce_op="sum")
        counts = trainer.strategy.reduce(self.counts, reduce_op="sum")
        mean = sums / counts.clamp_min(1)[:, None]
        out = {}
        for name, (wd, wr) in zip(pl_module.class_names, mean.tolist()):
            pl_module.log(f"{stage}/gate_depth_{name}", wd)
            pl_module.log(f"{stage}/gate_reflectance_{name}", wr)
            out[name] = {"depth": wd, "reflectance": wr}
        if stage == "test":
            self.results = {"gate_weights": out}

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        self._epoch_end(trainer, pl_module, "val")

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        self._epoch_end(trainer, pl_module, "test")

    def report(self) -> dict:
        return self.results
