"""LightningModule with the paper's recipe: cross-entropy, SGD (lr 1e-4, momentum 0.9, weight
decay 5e-4); torchmetrics accuracy. One step serves train, val and test; what the test shows
beyond accuracy (confusion, gate weights, Grad-CAM, rotation) lives in callbacks, which
receive each step's outputs."""

from __future__ import annotations

import lightning as L
import torch
import torch.nn.functional as F
from torch import nn
from torchmetrics.classification import MulticlassAccuracy

from .. import CATEGORIES
from ..core.errors import ConfigError

STAGES = ("train", "val", "test")
# constant: the paper's fixed rate; cosine: annealed to 0 over the run's steps, for short
# schedules, whose last epochs at a fixed high rate leave the weights wherever a step threw them
SCHEDULES = ("constant", "cosine")


class PlaceClassifier(L.LightningModule):
    def __init__(self, net: nn.Module, lr: float = 1e-4, momentum: float = 0.9,
                 weight_decay: float = 5e-4, schedule: str = "constant",
                 class_names: list[str] | None = None, model_name: str = "",
                 modality: str = "", in_channels: int = 1, model_kwargs: dict | None = None,
                 fold: int | None = None,
                 data_fingerprint: str = "", input_sensor: dict | None = None,
                 input_intensity_scale: float | str = "auto", input_reflectance: str = "raw",
                 freeze: str | None = None, label_smoothing: float = 0.0,
                 average_from: float | None = None):
        # fold and data_fingerprint travel in the checkpoint: a fusion refuses a member trained
        # on another fold (whose training set held this fold's test set) or other data. The
        # sensor, intensity scale and reflectance scale do too: predict projects new scans as training did.
        super().__init__()
        if schedule not in SCHEDULES:
            raise ConfigError(f"optim.schedule={schedule!r}: expected one of {', '.join(SCHEDULES)}")
        if not 0 <= float(label_smoothing) < 1:
            raise ConfigError(f"optim.label_smoothing={label_smoothing}: in [0, 1) (0: off)")
        self.label_smoothing = float(label_smoothing)
        from ..callbacks.averaging import check_average_from

        check_average_from(average_from)  # refused here by key; train.py adds the averaging
        self.save_hyperparameters(ignore=["net"])
        self.net = net
        from .parents import frozen_features

        self._frozen_norms = frozen_features(net, freeze)  # freeze=features: held in eval mode
        self.class_names = list(class_names or CATEGORIES)
        for stage in STAGES:  # train_acc, val_acc, test_acc
            setattr(self, f"{stage}_acc", MulticlassAccuracy(len(self.class_names), average="micro",
                                                             validate_args=False))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def on_train_start(self) -> None:
        # Lightning's fit keeps the mode a module was in: one evaluated just before (a fusion
        # whose gate data was computed, a study's repeated fits) would train without dropout
        self.train()

    def train(self, mode: bool = True):
        super().train(mode)
        for norm in getattr(self, "_frozen_norms", ()):  # frozen features keep their statistics
            norm.eval()
        return self

    def _step(self, batch, stage: str) -> dict:
        x, y = batch
        target = self._target_batch(len(x)) if stage == "train" else None
        # label smoothing shapes training only: the val and test losses stay comparable
        smooth = self.label_smoothing if stage == "train" else 0.0
        if target is None:
            out = self(x)
            # on log-probabilities too: their log-softmax is themselves
            loss = F.cross_entropy(out, y, label_smoothing=smooth)
            if stage == "train" and hasattr(self.net, "penalty"):  # the gate's pull to even weights
                loss = loss + self.net.penalty()
        else:  # data.target: one forward of source and target scans, CORAL on fc1's features
            from .coral import coral_loss

            features = {}
            hook = self.net.fc1.register_forward_hook(lambda m, i, o: features.update(fc1=o))
            try:
                both = self(torch.cat([x, target.to(x.dtype)]))
            finally:
                hook.remove()
            out, n = both[:len(x)], len(x)
            coral = coral_loss(features["fc1"][:n], features["fc1"][n:])
            self.log("train/coral", coral, on_step=True, on_epoch=True)
            loss = (F.cross_entropy(out, y, label_smoothing=smooth)
                    + self.trainer.datamodule.target_weight * coral)
        acc = getattr(self, f"{stage}_acc")
        acc(out, y.argmax(1) if y.ndim == 2 else y)  # sector_mix's soft targets: their larger part
        train = stage == "train"
        # val / test: epoch means over all ranks (shards may differ in size under DDP)
        self.log(f"{stage}/loss", loss, on_step=train, on_epoch=True, prog_bar=stage != "test",
                 sync_dist=not train)
        self.log(f"{stage}/acc", acc, on_step=False, on_epoch=True, prog_bar=stage == "val")
        return {"loss": loss, "outputs": out.detach()}

    def _target_batch(self, n: int) -> torch.Tensor | None:
        trainer = getattr(self, "_trainer", None)
        dm = getattr(trainer, "datamodule", None) if trainer is not None else None
        if dm is None or getattr(dm, "target_x", None) is None:
            return None
        if not isinstance(getattr(self.net, "fc1", None), nn.Module):
            raise ConfigError(f"data.target aligns fc1's features (CORAL): {self.hparams.model_name} "
                              "has no fc1")
        return dm.target_batch(n)

    def training_step(self, batch, batch_idx):
        return self._step(batch, "train")

    def validation_step(self, batch, batch_idx):
        return self._step(batch, "val")

    def test_step(self, batch, batch_idx):
        return self._step(batch, "test")

    def configure_optimizers(self):
        h = self.hparams
        trainable = [p for p in self.parameters() if p.requires_grad]  # fusion: the gate only
        sgd = torch.optim.SGD(trainable, lr=h.lr, momentum=h.momentum,
                              weight_decay=h.weight_decay)
        if h.schedule == "constant":  # old checkpoints load with the default
            return sgd
        steps = max(int(self.trainer.estimated_stepping_batches), 1)
        cosine = torch.optim.lr_scheduler.CosineAnnealingLR(sgd, T_max=steps)
        return {"optimizer": sgd, "lr_scheduler": {"scheduler": cosine, "interval": "step"}}
