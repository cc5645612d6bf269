"""The model zoo: ``create(name, in_channels, num_classes)`` returns an ``nn.Module`` of logits."""

from __future__ import annotations

from torch import nn

from ..errors import ConfigError
from .vgg import VGG, vgg, vgg_hcc, vgg_hcc_rwmp, vgg_rwmp

MODELS = {"vgg": vgg, "vgg_hcc": vgg_hcc, "vgg_rwmp": vgg_rwmp, "vgg_hcc_rwmp": vgg_hcc_rwmp}


def create(name: str, in_channels: int = 1, num_classes: int = 6, **kwargs) -> nn.Module:
    if name not in MODELS:
        raise ConfigError(f"model={name!r} does not exist: choose one of {', '.join(MODELS)}")
    return MODELS[name](in_channels=in_channels, num_classes=num_classes, **kwargs)


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


__all__ = ["MODELS", "VGG", "count_parameters", "create"]
