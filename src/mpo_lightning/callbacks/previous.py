"""Keep the previous epoch's ``last.ckpt`` as ``last-previous.ckpt``: a ``last.ckpt`` damaged
after our own atomic save (a full disk, a copy cut short) still leaves a good one to resume.
Every checkpoint also records the run's config key, so that a resume never picks up the
checkpoint of other settings left in the same run folder."""

from __future__ import annotations

import os
from pathlib import Path

import lightning as L

PREVIOUS = "last-previous.ckpt"


class PreviousCheckpoint(L.Callback):
    """On the first checkpoint of each new step, before it is written, renames the
    ``last.ckpt`` of an earlier step."""

    def __init__(self, config_key: str | None = None):
        self._step = None
        self.config_key = config_key

    def on_save_checkpoint(self, trainer, pl_module, checkpoint) -> None:
        checkpoint["config_key"] = self.config_key
        if not trainer.is_global_zero or trainer.global_step == self._step:
            return
        self._step = trainer.global_step
        for folder in {Path(cb.dirpath) for cb in trainer.checkpoint_callbacks if cb.dirpath}:
            last = folder / "last.ckpt"
            if last.is_file():
                os.replace(last, last.with_name(PREVIOUS))
