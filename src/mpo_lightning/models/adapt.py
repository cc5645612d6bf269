"""Adaptation without labels: batch norm's statistics re-estimated on unlabelled scans of the
target sensor or place (AdaBN, Li et al. 2016), one layer after the other as in SqueezeSegV2's
progressive domain calibration: each layer's statistics are those of its inputs once every
earlier layer has been adapted. Only the running means and variances change; no weight, and
no label is read (the function takes scans only)."""

from __future__ import annotations

import copy

import torch
from torch import nn

BN = (nn.BatchNorm1d, nn.BatchNorm2d)


def batchnorm_layers(net: nn.Module, which: str | int = "conv") -> list[nn.modules.batchnorm._BatchNorm]:
    """The batch norms to adapt, in forward order: ``conv`` (those after a convolution: their
    statistics pool every pixel of every scan, so a handful of scans suffices), ``all`` (fc1's
    too, one value per scan), or an integer k: the first k after a convolution (the shallow
    layers, whose statistics are the sensor's and the scene's texture rather than the place)."""
    if which not in ("conv", "all"):
        k = int(which)
        if k < 1:
            from ..core.errors import ConfigError

            raise ConfigError(f"adapt_layers={which}: conv, all or a number of layers >= 1")
        return batchnorm_layers(net, "conv")[:k]
    kinds = (nn.BatchNorm2d,) if which == "conv" else BN
    return [m for m in net.modules() if isinstance(m, kinds) and m.track_running_stats]


@torch.no_grad()
def adapt_batchnorm(net: nn.Module, scans: torch.Tensor, which: str | int = "conv",
                    batch: int = 64) -> nn.Module:
    """A copy of ``net`` (eval mode) whose batch norms' running statistics are those of
    ``scans`` (N, C, H, W), layer by layer in forward order."""
    net = copy.deepcopy(net).eval()
    for layer in batchnorm_layers(net, which):
        total = count = square = None

        def capture(module, inputs):
            nonlocal total, count, square
            x = inputs[0].float()
            dims = [0, *range(2, x.dim())]  # every axis but the channels
            n = x.numel() // x.shape[1]
            s, q = x.sum(dims), (x * x).sum(dims)
            total, square = (s, q) if total is None else (total + s, square + q)
            count = n if count is None else count + n

        hook = layer.register_forward_pre_hook(capture)
        try:
            for i in range(0, len(scans), batch):  # eval mode: the earlier layers' new statistics
                net(scans[i:i + batch].float())
        finally:
            hook.remove()
        mean = total / count
        var = (square / count - mean * mean).clamp_min(0) * count / max(count - 1, 1)  # unbiased, as BN's
        layer.running_mean.copy_(mean)
        layer.running_var.copy_(var)
    return net
