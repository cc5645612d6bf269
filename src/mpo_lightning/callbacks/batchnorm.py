"""BatchNorm's running statistics start from the first training batch, not from 0 and 1.

Depth and reflectance are scaled to [0, 1], so the first convolutions' outputs have variances
near 1e-3, against BatchNorm's initial running variance of 1. With momentum 0.1 that 1 decays
as 0.9^steps: on a small training set (15 steps per epoch on the ``quick`` preset) the
eval-mode network sees activations ~100x too small for 4-5 epochs and predicts one class,
while its training loss falls. Training itself (batch statistics) is unchanged.
"""

from __future__ import annotations

import lightning as L
from torch import nn


class BatchNormWarmStart(L.Callback):
    """For the first step of a fresh run, every BatchNorm that has never been updated takes
    the batch's statistics as its running statistics (momentum None: a cumulative average,
    which after one batch is that batch's); its momentum is restored after the step."""

    def __init__(self):
        self._saved: list[tuple[nn.Module, float | None]] = []

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if trainer.global_step != 0:
            return
        for m in pl_module.modules():
            if (isinstance(m, nn.modules.batchnorm._BatchNorm) and m.track_running_stats
                    and int(m.num_batches_tracked) == 0):
                self._saved.append((m, m.momentum))
                m.momentum = None

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        for m, momentum in self._saved:
            m.momentum = momentum
        self._saved.clear()
