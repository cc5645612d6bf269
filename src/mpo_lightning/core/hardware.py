"""What the machine does fast: bf16 on this CPU, the default precision, determinism, and the
memory layout of the convolutions (``perf.channels_last``)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from .errors import ConfigError


@lru_cache(maxsize=1)
def cpu_has_fast_bf16() -> bool:
    """AMX or AVX-512 bf16 on this CPU (Linux flags): bf16 autocast then trains the VGG ~3x
    faster than fp32 with AMX (Xeon), ~2x with AVX-512 bf16 alone (2-core EPYC, one thread)."""
    flags = _cpuinfo()
    return " amx_bf16" in flags or " avx512_bf16" in flags


def default_precision() -> str:
    """bf16 mixed precision on GPUs and CPUs that do bf16 fast; fp32 elsewhere."""
    import torch

    if torch.cuda.is_available():
        return "bf16-mixed" if torch.cuda.is_bf16_supported() else "16-mixed"
    return "bf16-mixed" if cpu_has_fast_bf16() else "32-true"


def machine() -> dict:
    """What a run's wall time and its last bits depend on, for its ``metrics.json`` and the
    bench: one fp32 config, seed and deterministic algorithms trained on two CPUs (an AVX-512
    Xeon and an AVX-512 EPYC) ended other figures, while on one CPU it repeats bit for bit."""
    import platform

    import torch

    cpu = next((line.split(":", 1)[1].strip() for line in _cpuinfo().splitlines()
                if line.startswith("model name")), platform.processor() or platform.machine())
    gpu = torch.cuda.get_device_name() if torch.cuda.is_available() else None
    return {"cpu": cpu, "isa": torch.backends.cpu.get_cpu_capability(), "gpu": gpu,
            "threads": torch.get_num_threads(), "torch": torch.__version__}


def _cpuinfo() -> str:
    try:
        return Path("/proc/cpuinfo").read_text()
    except OSError:
        return ""


def default_deterministic() -> str | bool:
    """Deterministic algorithms on CPUs, where they cost nothing; on GPUs cuDNN's autotuned
    kernels are the point (``trainer.deterministic=true`` to insist)."""
    import torch

    return False if torch.cuda.is_available() else "warn"


def use_channels_last(net, setting) -> bool:
    """``perf.channels_last``: true, false or auto. Auto: channels_last unless a conv has
    fewer than 16 filters. Measured on an AMX CPU in bf16 (``python -m mpo_lightning.bench
    only=channels_last``), it trains vgg faster at widths 0.25-1 and ResNet-20 too, but vgg
    at width 0.125 (8 filters) slower; cuDNN's tensor-core convolutions also prefer it."""
    import torch

    if isinstance(setting, bool):
        return setting
    if setting != "auto":
        raise ConfigError(f"perf.channels_last={setting!r}: choose true, false or auto")
    filters = [m.out_channels for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    return bool(filters) and min(filters) >= 16
