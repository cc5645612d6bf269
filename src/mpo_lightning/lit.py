"""LightningModule with the paper's recipe: cross-entropy, SGD (lr 1e-4, momentum 0.9, weight
decay 5e-4); torchmetrics accuracy in total and per category."""

from __future__ import annotations

import lightning as L
import torch
import torch.nn.functional as F
from torch import nn
from torchmetrics.classification import MulticlassAccuracy, MulticlassConfusionMatrix

from . import CATEGORIES


class PlaceClassifier(L.LightningModule):
    def __init__(self, net: nn.Module, lr: float = 1e-4, momentum: float = 0.9,
                 weight_decay: float = 5e-4, class_names: list[str] | None = None,
                 model_name: str = "", modality: str = "", in_channels: int = 1,
                 model_kwargs: dict | None = None, fold: int | None = None,
                 data_fingerprint: str = ""):
        # fold and data_fingerprint travel in the checkpoint: a fusion refuses a member trained
        # on another fold (whose training set held this fold's test set) or other data.
        super().__init__()
        self.save_hyperparameters(ignore=["net"])
        self.net = net
        self.class_names = list(class_names or CATEGORIES)
        self.start_epoch: int | None = None  # set when fit starts (resumed runs: > 0)
        self.start_global_step: int | None = None
        k = len(self.class_names)
        self.train_acc = MulticlassAccuracy(k, average="micro", validate_args=False)
        self.val_acc = MulticlassAccuracy(k, average="micro", validate_args=False)
        self.test_acc = MulticlassAccuracy(k, average="micro", validate_args=False)
        self.test_per_class = MulticlassAccuracy(k, average="none", validate_args=False)
        self.test_confusion = MulticlassConfusionMatrix(k, validate_args=False)
        # adaptive fusion: per-category sums of the gate's (w_d, w_r), and counts
        self.register_buffer("_gate_sum", torch.zeros(k, 2), persistent=False)
        self.register_buffer("_gate_n", torch.zeros(k), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def on_train_start(self) -> None:
        # The epoch fit starts from: 0 for a fresh run, the restored one when resuming.
        self.start_epoch, self.start_global_step = self.current_epoch, self.global_step

    def training_step(self, batch, batch_idx):
        x, y = batch
        logits = self(x)
        loss = F.cross_entropy(logits, y)
        self.train_acc(logits, y)
        self.log("train/loss", loss, on_step=True, on_epoch=True, prog_bar=True)
        self.log("train/acc", self.train_acc, on_step=False, on_epoch=True)
        return loss

    def validation_step(self, batch, batch_idx):
        x, y = batch
        logits = self(x)
        self.val_acc(logits, y)
        self.log("val/loss", F.cross_entropy(logits, y), on_epoch=True, prog_bar=True, sync_dist=True)
        self.log("val/acc", self.val_acc, on_epoch=True, prog_bar=True)
        self._accumulate_gate(y)

    def on_validation_epoch_end(self) -> None:
        self._log_gate("val")

    def test_step(self, batch, batch_idx):
        x, y = batch
        logits = self(x)
        self.test_acc(logits, y)
        self.test_per_class.update(logits, y)
        self.test_confusion.update(logits, y)
        self.log("test/loss", F.cross_entropy(logits, y), on_epoch=True, sync_dist=True)
        self.log("test/acc", self.test_acc, on_epoch=True)
        self._accumulate_gate(y)

    def _accumulate_gate(self, y: torch.Tensor) -> None:
        w = getattr(self.net, "last_weights", None)
        if w is not None:
            self._gate_sum.index_add_(0, y, w.to(self._gate_sum))
            self._gate_n += torch.bincount(y, minlength=len(self.class_names)).to(self._gate_n)

    def _log_gate(self, stage: str) -> dict | None:
        if not self._gate_n.any():
            return None
        mean = self._gate_sum / self._gate_n.clamp_min(1)[:, None]
        out = {}
        for name, (wd, wr) in zip(self.class_names, mean.tolist()):
            self.log(f"{stage}/gate_depth_{name}", wd)
            self.log(f"{stage}/gate_reflectance_{name}", wr)
            out[name] = {"depth": wd, "reflectance": wr}
        self._gate_sum.zero_()
        self._gate_n.zero_()
        return out

    def on_test_epoch_end(self) -> None:
        per_class = self.test_per_class.compute()
        for name, acc in zip(self.class_names, per_class):
            self.log(f"test/acc_{name}", acc)
        self.test_results = {
            "per_category": {n: float(a) * 100 for n, a in zip(self.class_names, per_class)},
            "confusion": self.test_confusion.compute().tolist(),
        }
        gate = self._log_gate("test")
        if gate:
            self.test_results["gate_weights"] = gate
        self._confusion_figure()
        self.test_confusion.reset()

    def _confusion_figure(self) -> None:
        """torchmetrics' own plot of the confusion matrix, to TensorBoard and the run dir."""
        if self.trainer is None or not self.trainer.is_global_zero:
            return
        from pathlib import Path

        from .figures import log_figure, save

        fig, _ = self.test_confusion.plot(labels=self.class_names)
        fig.set_size_inches(6.5, 5.5)
        fig.tight_layout()
        log_figure(self.trainer, "test/confusion", fig)
        save(fig, Path(self.trainer.default_root_dir) / "figures" / "confusion.png")
        self.test_per_class.reset()

    def configure_optimizers(self):
        h = self.hparams
        trainable = [p for p in self.parameters() if p.requires_grad]  # fusion: the gate only
        return torch.optim.SGD(trainable, lr=h.lr, momentum=h.momentum,
                               weight_decay=h.weight_decay)
