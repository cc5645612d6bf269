"""Shared by ``explain`` and ``predict``: a checkpoint's model and scans read for it through
the same readers and projection as training data."""

from __future__ import annotations

import glob
import sys
from pathlib import Path

import numpy as np
import torch

from .data.cache import _read_any
from .data.datamodule import CHANNELS
from .data.io import PANORAMA_SUFFIXES, SCAN_SUFFIXES
from .data.projection import Sensor
from .errors import ConfigError, MPOError, ScanError


def parse_args(argv: list[str], required: tuple[str, ...], optional: dict, usage: str) -> dict:
    """``key=value`` arguments, as the Hydra entry point takes them."""
    if any(a in ("-h", "--help") for a in argv):
        print(usage)
        sys.exit(0)
    args = dict(optional)
    for a in argv:
        key, sep, value = a.partition("=")
        if not sep or key not in (*required, *optional):
            raise ConfigError(f"unexpected argument {a!r}\n{usage}")
        args[key] = value
    missing = [k for k in required if not args.get(k)]
    if missing:
        raise ConfigError(f"{missing[0]}= is required\n{usage}")
    return args


def load_model(ckpt: str | Path):
    from .models import load_checkpoint_model

    if not Path(ckpt).is_file():
        raise ConfigError(f"ckpt={ckpt}: no such file")
    net, hp = load_checkpoint_model(ckpt)
    # channels_last: oneDNN's fastest layout at batch 1 on CPUs (15 -> 11 ms for vgg in bf16)
    return net.eval().to(memory_format=torch.channels_last), hp


def read_input(path: str | Path, hp: dict, sensor: Sensor | None = None) -> torch.Tensor:
    """A scan or panorama file as the model's input (C, 32, 384)."""
    sensor = sensor or Sensor()
    pano, has_reflectance, _ = _read_any(Path(path), sensor)
    channels = CHANNELS[hp.get("modality") or "depth"]
    if 1 in channels and not has_reflectance:
        raise ScanError(f"{path}: has no reflectance, but the model was trained on "
                        f"{hp.get('modality')}")
    return torch.from_numpy(np.ascontiguousarray(pano[channels]))


def expand_inputs(spec: str) -> list[Path]:
    """A file, a directory (searched recursively) or a glob pattern."""
    p = Path(spec)
    suffixes = set(SCAN_SUFFIXES) | set(PANORAMA_SUFFIXES)
    if p.is_dir():
        files = sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in suffixes)
    elif p.is_file():
        files = [p]
    else:
        files = sorted(Path(f) for f in glob.glob(spec, recursive=True) if Path(f).is_file())
    if not files:
        raise ConfigError(f"input={spec}: no scan files found")
    return files


def run_cli(fn) -> None:
    try:
        fn(sys.argv[1:])
    except MPOError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
