"""What the benches share: timings (the best of several rounds, side by side) and where the
real scans are."""

from __future__ import annotations

import math
import os
import time
from pathlib import Path


def best_of(fn, repeat: int = 5, number: int = 20) -> float:
    """Best mean seconds per call over ``repeat`` rounds of ``number`` calls."""
    return best_of_interleaved([fn], repeat, number)[0]


def best_of_interleaved(fns, repeat: int = 5, number: int = 20) -> list[float]:
    """:func:`_best_of` for several functions, their rounds taken in turn: a ratio of two
    is not skewed by the machine's speed drifting between them (these are shared)."""
    for fn in fns:
        fn()
    best = [math.inf] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            for _ in range(number):
                fn()
            best[i] = min(best[i], (time.perf_counter() - t) / number)
    return best


def shared_dir(shared: str | None = None) -> Path:
    """The shared real data: ``shared``, else ``$MPO_SHARED_DIR``, else ``../shared`` beside
    the checkout."""

    return Path(shared or os.environ.get("MPO_SHARED_DIR", Path(__file__).resolve().parents[4] / "shared"))
