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
