"""The model zoo: ``create(name, in_channels, num_classes)`` returns an ``nn.Module`` of logits
(log-probabilities where the model's spec says so: the two fusions of trained members). Every
model registers itself (:mod:`.registry`); ``list_models()`` names them."""

from __future__ import annotations

from torch import nn

from ..core.errors import ConfigError
from .checkpoints import check_provenance, load_checkpoint_model, load_member
from .registry import ModelSpec, list_models, model_spec, register_model, unregister_model
from .zoo.fusion import AdaptiveFusion, LateFusion, SoftmaxAverage
from .zoo.resnet import ResNet20
from .zoo.vgg import VGG


def create(name: str, in_channels: int = 1, num_classes: int = 6, **kwargs) -> nn.Module:
    spec = model_spec(name)
    if spec.multimodal and in_channels != 2:
        raise ConfigError(f"model={name} fuses depth and reflectance: it needs data.modality=both")
    if spec.needs_members:
        members = kwargs.pop("members", None) or {}
        missing = {"depth", "reflectance"} - set(members)
        if missing:
            raise ConfigError(f"model.members.{sorted(missing)[0]} is not set (a checkpoint of the "
                              f"fold's uni-modal model)")
        nets = [load_member(members[m], m) for m in ("depth", "reflectance")]
        return spec.builder(*nets, **kwargs)
    try:
        return spec.builder(in_channels=in_channels, num_classes=num_classes, **kwargs)
    except TypeError as exc:  # an unknown model.* key
        raise ConfigError(f"model={name}: {exc}") from exc


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


__all__ = ["VGG", "AdaptiveFusion", "LateFusion", "ModelSpec", "ResNet20", "SoftmaxAverage",
           "check_provenance", "count_parameters", "create", "list_models", "load_checkpoint_model",
           "load_member", "model_spec", "register_model", "unregister_model"]
