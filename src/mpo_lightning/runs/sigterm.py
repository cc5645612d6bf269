"""Stopping a run on SIGTERM (a scheduler's preemption, ``kill``): at once, in every phase.

Lightning stops ``fit`` at the end of the step that was running, but lets a test run on to
its end, rotation sweep and Grad-CAM included (minutes of a quick run). A test writes nothing
until it ends (``metrics.json`` atomically, last), so stopping it half-way loses only the test:
the same command resumes from ``last.ckpt`` with nothing left to train and tests again."""

from __future__ import annotations

import signal
import sys
import threading
from contextlib import contextmanager

EXIT_CODE = 128 + signal.SIGTERM  # what a shell reports for a process ended by SIGTERM


def _sigterm_exception():
    from lightning.pytorch.utilities.exceptions import SIGTERMException

    return SIGTERMException


def is_sigterm(exc: BaseException) -> bool:
    """Whether ``exc`` is Lightning's SIGTERM stop (without importing Lightning to ask)."""
    module = sys.modules.get("lightning.pytorch.utilities.exceptions")
    return module is not None and isinstance(exc, module.SIGTERMException)


@contextmanager
def stop_at_once(trainer):
    """Around ``trainer.test``: a SIGTERM that arrived after fit's last step stops here, and
    one that arrives during the test stops it where it is. Lightning's own handler, installed
    when the test starts, calls the one found installed (this one) after its own."""
    if trainer.received_sigterm:
        raise _sigterm_exception()
    if threading.current_thread() is not threading.main_thread():  # signals reach the main one
        yield
        return
    stop = _sigterm_exception()

    def handler(signum, frame):
        raise stop

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
