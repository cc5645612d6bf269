"""Small shared helpers: atomic writes and the precision default."""

from __future__ import annotations

import json
import os
import tempfile
from functools import lru_cache
from pathlib import Path


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write to a temporary file beside ``path`` and rename: readers never see half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: str | Path, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, default=str) + "\n")


@lru_cache(maxsize=1)
def cpu_has_fast_bf16() -> bool:
    """AMX or AVX-512 bf16 on this CPU (Linux flags): bf16 autocast is then ~3x faster."""
    try:
        flags = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return " amx_bf16" in flags or " avx512_bf16" in flags


def default_precision() -> str:
    """bf16 mixed precision on GPUs and CPUs that do bf16 fast; fp32 elsewhere."""
    import torch

    if torch.cuda.is_available():
        return "bf16-mixed" if torch.cuda.is_bf16_supported() else "16-mixed"
    return "bf16-mixed" if cpu_has_fast_bf16() else "32-true"


def default_deterministic() -> str | bool:
    """Deterministic algorithms on CPUs, where they cost nothing; on GPUs cuDNN's autotuned
    kernels are the point (``trainer.deterministic=true`` to insist)."""
    import torch

    return False if torch.cuda.is_available() else "warn"
