"""Callbacks whose results go into a run's ``metrics.json``: each :class:`Reports` callback
says what it measured through :meth:`Reports.report`."""

from __future__ import annotations

import lightning as L


class Reports(L.Callback):
    """A callback with results for ``metrics.json`` (empty until it has measured something)."""

    def report(self) -> dict:
        return {}


def collect_reports(trainer: L.Trainer) -> dict:
    """What every reporting callback of ``trainer`` measured, merged."""
    out: dict = {}
    for cb in trainer.callbacks:
        if isinstance(cb, Reports):
            out.update(cb.report())
    return out


class FitStart(Reports):
    """Where fit started: epoch and optimiser step 0 for a fresh run, the restored ones when
    Lightning resumed from ``last.ckpt`` (proof that a resume is not a restart)."""

    def __init__(self):
        self.results: dict = {"start_epoch": None, "start_global_step": None}

    def on_train_start(self, trainer, pl_module) -> None:
        self.results = {"start_epoch": trainer.current_epoch, "start_global_step": trainer.global_step}

    def on_fit_end(self, trainer, pl_module) -> None:
        if self.results["start_epoch"] is None:  # resumed with nothing left: no train loop ran
            self.on_train_start(trainer, pl_module)

    def report(self) -> dict:
        return self.results
