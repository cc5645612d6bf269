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


def gradcam_pair(net: nn.Module, x: torch.Tensor, target: torch.Tensor, layer: str = "pool5"
                 ) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """Per stream, (ReLU'd, signed) maps (N, H, W) for class ``target``, unnormalised: the
    paper's Grad-CAM, ReLU(sum_k alpha_k A_k), and the sum itself, from one backward pass."""
    out = {}
    with attribution_mode(net):
        x = x.detach().clone().float()  # normal tensors, not inference tensors
        target = target.detach().clone() if torch.is_tensor(target) else target
        for stream, module in gradcam_layers(net, layer).items():
            cam = LayerGradCam(net, module).attribute(x, target=target, relu_attributions=False)
            cam = cam.detach()
            out[stream] = (upsample_circular(cam.clamp_min(0), x.shape[-2:])[:, 0],
                           upsample_circular(cam, x.shape[-2:])[:, 0])
    return out


def gradcam(net: nn.Module, x: torch.Tensor, target: torch.Tensor, layer: str = "pool5",
            signed: bool = False) -> dict[str, torch.Tensor]:
    """Raw (unnormalised) maps (N, H, W) per stream for class ``target``: non-negative as in
    the paper, or ``signed`` (negative where the features argue against the class)."""
    return {s: pair[1 if signed else 0] for s, pair in gradcam_pair(net, x, target, layer).items()}


@torch.no_grad()
def zero_feature_logits(net: nn.Module, x: torch.Tensor, layer: str = "pool5") -> torch.Tensor:
    """The scores (N, K) with the Grad-CAM layer's output of every stream set to zero: what
    the layers after it give without any evidence from the image (their biases). A class whose
    score is highest here is told apart by the absence of the others' evidence, and its
    ReLU'd Grad-CAM can be zero everywhere."""
    hooks = [m.register_forward_hook(lambda mod, inp, out: torch.zeros_like(out))
             for m in gradcam_layers(net, layer).values()]
    try:
        with attribution_mode(net), torch.no_grad():
            return net(x.float())
    finally:
        for h in hooks:
            h.remove()
