"""ResNet-20 of He et al.'s CIFAR-10 experiment (3 stages x 3 basic blocks, 16/32/64 filters),
the paper's ResNet baseline; ``hcc=True`` pads circularly along the width."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ..registry import register_model
from .layers import conv3x3


class BasicBlock(nn.Module):
    def __init__(self, in_channels: int, out_channels: int, stride: int = 1, hcc: bool = False):
        super().__init__()
        self.conv1 = conv3x3(in_channels, out_channels, hcc)
        self.conv1.stride = (stride, stride)
        self.bn1 = nn.BatchNorm2d(out_channels)
        self.conv2 = conv3x3(out_channels, out_channels, hcc)
        self.bn2 = nn.BatchNorm2d(out_channels)
        self.shortcut_channels = out_channels - in_channels
        self.stride = stride

    def shortcut(self, x: torch.Tensor) -> torch.Tensor:
        # Option A of the paper: subsample and zero-pad channels (no parameters).
        if self.stride > 1:
            x = x[:, :, :: self.stride, :: self.stride]
        if self.shortcut_channels:
            x = F.pad(x, (0, 0, 0, 0, self.shortcut_channels // 2,
                          self.shortcut_channels - self.shortcut_channels // 2))
        return x

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = F.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return F.relu(out + self.shortcut(x))


class ResNet20(nn.Module):

    def __init__(self, in_channels: int = 1, num_classes: int = 6, width: float = 1.0,
                 hcc: bool = False, blocks: int = 3):
        super().__init__()
        filters = [max(1, int(round(f * width))) for f in (16, 32, 64)]
        self.conv1 = conv3x3(in_channels, filters[0], hcc)
        self.bn1 = nn.BatchNorm2d(filters[0])
        layers, channels = [], filters[0]
        for stage, f in enumerate(filters):
            for b in range(blocks):
                layers.append(BasicBlock(channels, f, 2 if stage > 0 and b == 0 else 1, hcc))
                channels = f
        self.layers = nn.Sequential(*layers)
        self.out_channels = channels
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.fc = nn.Linear(channels, num_classes)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(F.relu(self.bn1(self.conv1(x))))

    def gradcam_layers(self, layer: str = "pool5") -> dict[str, nn.Module]:
        """No pool5 here: Grad-CAM on the last stage's output (8 x 96) stands in for it."""
        return {"": self.layers if layer == "pool5" else getattr(self, layer)}

    def embed(self, features: torch.Tensor) -> torch.Tensor:
        """The pooled features the head classifies."""
        return torch.flatten(self.pool(features), 1)

    def classify(self, features: torch.Tensor) -> torch.Tensor:
        return self.fc(self.embed(features))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.classify(self.forward_features(x))


@register_model()
def resnet20(**kw) -> ResNet20:
    return ResNet20(**kw)
