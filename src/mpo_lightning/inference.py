"""Shared by ``explain`` and ``predict``: a checkpoint's model and scans read for it through
the same readers and projection as training data."""

from __future__ import annotations

import copy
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
    """The checkpoint's model in eval mode and fp32, as trained (Grad-CAM needs it so)."""
    from .models import load_checkpoint_model

    if not Path(ckpt).is_file():
        raise ConfigError(f"ckpt={ckpt}: no such file")
    net, hp = load_checkpoint_model(ckpt)
    return net.eval(), hp


def inference_dtype(precision: str = "auto") -> torch.dtype:
    """Weights' dtype for CPU inference. ``auto``: bf16 where the CPU has AMX / AVX-512 bf16
    (as training's default precision there), fp32 elsewhere."""
    from .utils import cpu_has_fast_bf16

    if precision == "auto":
        precision = "bf16" if cpu_has_fast_bf16() else "32"
    if precision not in ("bf16", "32"):
        raise ConfigError(f"precision={precision}: choose auto, bf16 or 32")
    return torch.bfloat16 if precision == "bf16" else torch.float32


def prepare_for_inference(net: torch.nn.Module, dtype: torch.dtype = torch.float32) -> torch.nn.Module:
    """Batch norm folded into the conv / linear layer before it, channels_last (oneDNN's
    fastest layout at batch 1) and weights in ``dtype``. bf16 weights rather than autocast:
    no per-layer casts, so the VGG takes ~5 ms a scan on an AMX CPU instead of ~8."""
    from torch.nn.utils.fusion import fuse_conv_bn_eval, fuse_linear_bn_eval

    net = copy.deepcopy(net).eval()
    pairs = ((torch.nn.Conv2d, torch.nn.BatchNorm2d, fuse_conv_bn_eval),
             (torch.nn.Linear, torch.nn.BatchNorm1d, fuse_linear_bn_eval))
    for seq in [m for m in net.modules() if isinstance(m, torch.nn.Sequential)]:
        names = list(seq._modules)
        for a, b in zip(names, names[1:]):
            first, second = seq._modules[a], seq._modules[b]
            for layer, norm, fuse in pairs:
                if type(second) is norm and isinstance(first, layer) and second.track_running_stats:
                    seq._modules[a], seq._modules[b] = fuse(first, second), torch.nn.Identity()
    return net.to(dtype=dtype, memory_format=torch.channels_last)


@torch.inference_mode()
def forward(net: torch.nn.Module, x: torch.Tensor) -> torch.Tensor:
    """Outputs in fp32 of a model from :func:`prepare_for_inference` on a (N, C, H, W) batch."""
    dtype = next(net.parameters()).dtype
    return net(x.to(dtype).contiguous(memory_format=torch.channels_last)).float()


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
