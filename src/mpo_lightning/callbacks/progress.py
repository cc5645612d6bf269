"""One line per training epoch where the output is not a terminal (a log file, CI, nohup):
Lightning's Rich progress bar draws only on a terminal, so a 50-minute run written to a file
would say nothing between its model summary and its test."""

from __future__ import annotations

import logging
import sys
import time

import lightning as L

log = logging.getLogger("mpo_lightning.train")


def _minutes(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


class EpochLines(L.Callback):
    """``epoch 3/12: train/loss 0.412, train/acc 0.808; 3 min 40 s an epoch, ~33 min 0 s left``."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stdout

    def on_train_start(self, trainer, pl_module):
        self.start = time.perf_counter()
        self.first_epoch = trainer.current_epoch

    def on_train_epoch_end(self, trainer, pl_module):
        if self.stream.isatty() or trainer.sanity_checking or trainer.global_rank:
            return
        done = trainer.current_epoch + 1 - self.first_epoch
        each = (time.perf_counter() - self.start) / max(done, 1)
        total = trainer.max_epochs if trainer.max_epochs and trainer.max_epochs > 0 else None
        metrics = {}  # a metric logged per step and per epoch: the epoch's mean, once
        for key in ("train/loss", "train/loss_epoch", "train/acc", "val/loss", "val/acc"):
            if key in trainer.callback_metrics:
                metrics[key.removesuffix("_epoch")] = float(trainer.callback_metrics[key])
        shown = ", ".join(f"{k} {v:.3f}" for k, v in metrics.items())
        left = f", ~{_minutes(each * (total - trainer.current_epoch - 1))} left" if total else ""
        log.info("epoch %d%s: %s; %s an epoch%s", trainer.current_epoch + 1,
                 f"/{total}" if total else "", shown or "no metrics", _minutes(each), left)
