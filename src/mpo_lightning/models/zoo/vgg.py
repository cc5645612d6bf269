"""The paper's baseline (table "Baseline Architecture"): VGG-11 with batch norm and a shrunk
classifier, optionally with HCC convolutions and row-wise max pooling before fc1 (``row_pool``:
``max``, the paper's, or ``max+mean``, each row's mean beside its maximum)."""

from __future__ import annotations

import torch
from torch import nn

from ...core.errors import ConfigError
from ..registry import register_model
from .layers import ConvBNReLU, RowWiseMaxPool

# (stack, filters of each conv in the stack)
STACKS = (("conv1", (64,)), ("conv2", (128,)), ("conv3", (256, 256)), ("conv4", (512, 512)),
          ("conv5", (512, 512)))
ROW_POOLS = ("max", "max+mean")


class VGG(nn.Module):
    def __init__(self, in_channels: int = 1, num_classes: int = 6, width: float = 1.0,
                 hcc: bool = False, rwmp: bool = False, fc_units: int = 128, dropout: float = 0.5,
                 input_size: tuple[int, int] = (32, 384), row_pool: str = "max"):
        super().__init__()
        if row_pool not in ROW_POOLS or (row_pool != "max" and not rwmp):
            raise ConfigError(f"model.row_pool={row_pool}: one of {', '.join(ROW_POOLS)}, and only with "
                              "row-wise max pooling (vgg_rwmp, vgg_hcc_rwmp)")
        self.hcc, self.rwmp = hcc, rwmp
        layers: dict[str, nn.Module] = {}
        channels = in_channels
        for i, (stack, filters) in enumerate(STACKS, start=1):
            for j, f in enumerate(filters, start=1):
                name = stack if len(filters) == 1 else f"{stack}_{j}"
                out = max(1, int(round(f * width)))
                layers[name] = ConvBNReLU(channels, out, hcc)
                channels = out
            layers[f"pool{i}"] = nn.MaxPool2d(2, 2)
        self.features = nn.Sequential()
        for name, module in layers.items():
            self.features.add_module(name, module)
        self.out_channels = channels  # of pool5, the input of fusion gates and Grad-CAM
        h, w = input_size[0] // 32, input_size[1] // 32
        self.rwmp_layer = RowWiseMaxPool(row_pool == "max+mean") if rwmp else nn.Identity()
        fc_in = channels * h * ((2 if row_pool == "max+mean" else 1) if rwmp else w)
        self.fc1 = nn.Sequential(nn.Linear(fc_in, fc_units, bias=False), nn.BatchNorm1d(fc_units),
                                 nn.ReLU(inplace=True))
        self.drop = nn.Dropout(dropout)
        self.fc2 = nn.Linear(fc_units, num_classes)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    @property
    def pool5(self) -> nn.Module:
        return self.features.pool5

    def forward_features(self, x: torch.Tensor) -> torch.Tensor:
        """pool5 activations (N, C, 1, 12)."""
        return self.features(x)

    def gradcam_layers(self, layer: str = "pool5") -> dict[str, nn.Module]:
        """The layer Grad-CAM attributes to, per stream (one stream here)."""
        return {"": getattr(self.features, layer)}

    def embed(self, features: torch.Tensor) -> torch.Tensor:
        """fc1's output on pool5: the space the head classifies (and typicality is measured in)."""
        return self.fc1(torch.flatten(self.rwmp_layer(features), 1))

    def classify(self, features: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.drop(self.embed(features)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.classify(self.forward_features(x))


@register_model()
def vgg(**kw) -> VGG:
    return VGG(hcc=False, rwmp=False, **kw)


@register_model()
def vgg_hcc(**kw) -> VGG:
    return VGG(hcc=True, rwmp=False, **kw)


@register_model()
def vgg_rwmp(**kw) -> VGG:
    return VGG(hcc=False, rwmp=True, **kw)


@register_model()
def vgg_hcc_rwmp(**kw) -> VGG:
    return VGG(hcc=True, rwmp=True, **kw)
