"""The paper's two layers for panoramas: horizontal circular convolution (HCC) and row-wise
max pooling (RWMP)."""

from __future__ import annotations

import torch
from torch import nn


class HCConv2d(nn.Conv2d):
    """Convolution padded circularly along the width (azimuth) and with zeros along the
    height, so features and gradients flow across the 0/360 degree seam."""

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int = 3, **kwargs):
        pad = kernel_size // 2
        super().__init__(in_channels, out_channels, kernel_size, padding=(pad, 0), **kwargs)
        self.circular_pad = pad

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # the wrap as slices and a concat (not F.pad's "circular"): ONNX Slice + Concat, which
        # every runtime has, where a circular pad exports to Pad(mode="wrap") of opset 19
        p = self.circular_pad
        return super().forward(torch.cat([x[..., -p:], x, x[..., :p]], dim=-1))


class RowWiseMaxPool(nn.Module):
    """Maximum over each row of the feature map: (N, C, H, W) -> (N, C, H, 1). Invariant to
    horizontal shifts (Shi et al., DeepPano). ``with_mean`` (``model.row_pool=max+mean``) also
    gives each row's mean, (N, 2C, H, 1), as shift-invariant: the maximum says a feature is
    somewhere in the row, the mean how much of the row has it (one open side, or all round)."""

    def __init__(self, with_mean: bool = False):
        super().__init__()
        self.with_mean = with_mean

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        peak = torch.amax(x, dim=-1, keepdim=True)
        return torch.cat([peak, x.mean(dim=-1, keepdim=True)], dim=1) if self.with_mean else peak


def conv3x3(in_channels: int, out_channels: int, hcc: bool = False) -> nn.Conv2d:
    if hcc:
        return HCConv2d(in_channels, out_channels, 3, bias=False)
    return nn.Conv2d(in_channels, out_channels, 3, padding=1, bias=False)


class ConvBNReLU(nn.Sequential):
    def __init__(self, in_channels: int, out_channels: int, hcc: bool = False):
        super().__init__(conv3x3(in_channels, out_channels, hcc), nn.BatchNorm2d(out_channels),
                         nn.ReLU(inplace=True))
