"""The adaptive fusion's gate: its mean weights (w_depth, w_reflectance) per true category,
over validation (each epoch) and test, to TensorBoard and ``metrics.json``; and whether it
trusts the right member: each member's accuracy and confidence, how often exactly one of
them is right, and the AUROC of w_reflectance on those scans (reflectance right and depth
wrong the positives), for the test (and the last validation)."""

from __future__ import annotations

import torch

from ..models.gate_data import summary
from ..models.registry import model_spec
from .report import Reports


def gate_auroc(w_r: torch.Tensor, p_depth: torch.Tensor, p_reflectance: torch.Tensor,
               y: torch.Tensor) -> float | None:
    """AUROC of ``w_r`` separating the scans where only reflectance is right from those where
    only depth is; None where either kind is absent (it is then undefined)."""
    from torchmetrics.functional.classification import binary_auroc

    d, r = p_depth.argmax(1) == y, p_reflectance.argmax(1) == y
    one = d ^ r
    if r[one].all() or d[one].all():
        return None
    return float(binary_auroc(w_r[one].float(), r[one].long()))


def typicality_diagnosis(s: torch.Tensor, p_depth: torch.Tensor, p_reflectance: torch.Tensor,
                         y: torch.Tensor) -> dict:
    """Each member's mean typicality score and its AUROC for that member being wrong (None
    where it is always or never wrong)."""
    from torchmetrics.functional.classification import binary_auroc

    out = {}
    for i, (m, p) in enumerate((("depth", p_depth), ("reflectance", p_reflectance))):
        wrong = p.argmax(1) != y
        auroc = None if wrong.all() or not wrong.any() else float(binary_auroc(s[:, i], wrong.long()))
        out[m] = {"mean": float(s[:, i].mean()), "auroc_wrong": auroc}
    return out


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
        self.scans: list[tuple[torch.Tensor, ...]] = []
        self.typicality: list[torch.Tensor] = []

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
            self.scans.append((net.last_weights[:, 1].cpu(), *(p.cpu() for p in net.last_probs),
                               y.cpu()))
            s = getattr(net, "last_typicality", None)
            if s is not None and len(s) == len(y):
                self.typicality.append(s.cpu())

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
        diagnosis = {}
        if self.scans and trainer.world_size == 1:  # per scan: this rank's shard only under DDP
            w_r, pd, pr, y = (torch.cat(t) for t in zip(*self.scans))
            diagnosis = {**summary(pd, pr, y), "auroc_w_reflectance": gate_auroc(w_r, pd, pr, y),
                         "w_reflectance": float(w_r.mean())}
            if len(self.typicality) == len(self.scans):  # model.gate_typicality: s per member
                s = torch.cat(self.typicality)
                diagnosis["typicality"] = typicality_diagnosis(s, pd, pr, y)
        gate = self.results.setdefault("gate", {})
        if diagnosis:
            gate[stage] = diagnosis
        if stage == "test":
            self.results["gate_weights"] = out

    def on_validation_epoch_end(self, trainer, pl_module) -> None:
        self._epoch_end(trainer, pl_module, "val")

    def on_test_epoch_end(self, trainer, pl_module) -> None:
        self._epoch_end(trainer, pl_module, "test")

    def report(self) -> dict:
        return self.results
