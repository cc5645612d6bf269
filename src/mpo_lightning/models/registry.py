"""The model registry, as torchvision's: ``@register_model`` on a builder declares what the rest
of the framework asks of a model (the modalities it takes, whether it is built from trained
members, whether it returns log-probabilities, whether it reports gate weights), so that a
new model touches its own file and its config. Its Grad-CAM layers are its
``gradcam_layers(layer)`` method."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from torch import nn

from ..core.errors import ConfigError

UNIMODAL = ("depth", "reflectance")
BOTH = ("both",)


@dataclass(frozen=True)
class ModelSpec:
    name: str
    builder: Callable[..., nn.Module]
    modalities: tuple[str, ...] = UNIMODAL  # the data.modality values it takes
    needs_members: bool = False  # built from two trained uni-modal checkpoints of the fold
    log_probs: bool = False  # forward returns log-probabilities rather than logits
    gate_weights: bool = False  # forward leaves its (w_depth, w_reflectance) in ``last_weights``

    @property
    def multimodal(self) -> bool:
        return "both" in self.modalities


_REGISTRY: dict[str, ModelSpec] = {}


def register_model(name: str | None = None, **spec) -> Callable:
    """Decorator: ``@register_model("vgg")`` on a builder ``(in_channels, num_classes, **kw)``
    (for member fusions: ``(depth_net, reflectance_net, **kw)``)."""

    def wrap(builder: Callable) -> Callable:
        key = name or builder.__name__
        if key in _REGISTRY and _REGISTRY[key].builder is not builder:
            raise ValueError(f"model {key!r} is registered twice")
        _REGISTRY[key] = ModelSpec(key, builder, **spec)
        return builder

    return wrap


def unregister_model(name: str) -> None:
    _REGISTRY.pop(name, None)


def model_spec(name: str) -> ModelSpec:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(f"model={name!r} does not exist: choose one of {', '.join(_REGISTRY)}") from None


def list_models(*, trainable_from_scratch: bool | None = None) -> list[str]:
    """Registered names, in registration order; ``trainable_from_scratch=True``: those that
    need no trained members."""
    return [n for n, s in _REGISTRY.items()
            if trainable_from_scratch is None or (not s.needs_members) == trainable_from_scratch]
