"""Atomic writes: readers never see half a file (metrics, tables, figures, status)."""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path


def atomic_write_text(path: str | Path, text: str | bytes) -> None:
    """Write to a temporary file beside ``path`` and rename: readers never see half a file.
    The file gets the mode ``open`` would give it (0666 less the umask), not the temporary
    file's private 0600: a lab's shared results stay readable by the group."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # created as open() creates a file (the kernel applies the umask), under a name no other
    # writer picks (O_EXCL): mkstemp's would be 0600, and reading the umask means setting it,
    # which another thread creating a file meanwhile would see
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb" if isinstance(text, bytes) else "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_json(path: str | Path, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=2, default=str) + "\n")


def atomic_torch_save(obj, path: str | Path) -> None:
    """``torch.save`` through :func:`atomic_write_text`: no half-written tensors file."""
    import io

    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_text(path, buf.getvalue())
