"""Grad-CAM with Captum (``LayerGradCam``) for every model of the zoo, one map per stream."""

from __future__ import annotations

import contextlib

import torch
import torch.nn.functional as F
from captum.attr import LayerAttribution, LayerGradCam
from torch import nn

from ..core.errors import ConfigError


def gradcam_layers(net: nn.Module, layer: str = "pool5") -> dict[str, nn.Module]:
    """The layer to attribute to, per stream, as the model declares it (its ``gradcam_layers``
    method): ``{"": m}`` for one stream, ``{"depth": m, "reflectance": m}`` for late fusion
    and the fusions of trained members."""
    net = getattr(net, "_orig_mod", net)  # never the torch.compile wrapper
    try:
        return net.gradcam_layers(layer)
    except AttributeError:
        raise ConfigError(f"callbacks.gradcam.layer={layer!r}: no such layer in "
                          f"{type(net).__name__}") from None


def upsample_circular(cam: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Bilinear upsampling that wraps around the azimuth: pad one column circularly on each
    side, interpolate, crop. Without it the map's ends bend towards zero at the seam."""
    h, w = size
    scale = w // cam.shape[-1]
    padded = F.pad(cam, (1, 1, 0, 0), mode="circular")
    up = LayerAttribution.interpolate(padded, (h, w + 2 * scale), interpolate_mode="bilinear")
    return up[..., scale: scale + w]


@contextlib.contextmanager
def attribution_mode(net: nn.Module):
    """Grads on (also inside ``trainer.test``'s inference mode), eval mode, fp32; restored."""
    was_training = net.training
    net.eval()
    try:
        with torch.inference_mode(False), torch.enable_grad(), \
                torch.autocast("cuda", enabled=False), torch.autocast("cpu", enabled=False):
            yield
    finally:
        net.train(was_training)


def gradcam(net: nn.Module, x: torch.Tensor, target: torch.Tensor, layer: str = "pool5"
            ) -> dict[str, torch.Tensor]:
    """Raw (non-negative, unnormalised) maps (N, H, W) per stream, for class ``target``."""
    out = {}
    with attribution_mode(net):
        x = x.detach().clone().float()  # normal tensors, not inference tensors
        target = target.detach().clone() if torch.is_tensor(target) else target
        for stream, module in gradcam_layers(net, layer).items():
            cam = LayerGradCam(net, module).attribute(x, target=target, relu_attributions=True)
            out[stream] = upsample_circular(cam.detach(), x.shape[-2:])[:, 0]
    return out
