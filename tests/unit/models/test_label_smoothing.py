"""``optim.label_smoothing``: the training loss against smoothed targets, the val and test
losses against the labels themselves."""

import math

import pytest
import torch
from torch import nn

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.models.module import PlaceClassifier


class _Fixed(nn.Module):
    """Logits that put p = 0.9 on class 0 for every scan."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(()))

    def forward(self, x):
        p = torch.full((len(x), 6), 0.02)
        p[:, 0] = 0.9
        return p.log() + self.w


def test_label_smoothing_shapes_the_training_loss_only():
    x, y = torch.zeros(4, 1, 32, 384), torch.zeros(4, dtype=torch.long)
    module = PlaceClassifier(_Fixed(), label_smoothing=0.1)
    module.log = lambda *a, **k: None  # no trainer: the step's logging is not under test
    plain = -math.log(0.9)
    # (1 - e) on the label + e / 6 on each class: - sum q log p
    smoothed = -(0.9 + 0.1 / 6) * math.log(0.9) - 5 * (0.1 / 6) * math.log(0.02)
    assert module._step((x, y), "train")["loss"].item() == pytest.approx(smoothed, rel=1e-5)
    for stage in ("val", "test"):
        assert module._step((x, y), stage)["loss"].item() == pytest.approx(plain, rel=1e-5)
    off = PlaceClassifier(_Fixed())
    off.log = lambda *a, **k: None
    assert off._step((x, y), "train")["loss"].item() == pytest.approx(plain, rel=1e-5)
    for bad in (1.0, -0.1):
        with pytest.raises(ConfigError, match=rf"optim.label_smoothing={bad}: in \[0, 1\)"):
            PlaceClassifier(_Fixed(), label_smoothing=bad)
