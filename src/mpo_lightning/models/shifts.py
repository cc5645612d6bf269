"""A model's outputs at circular shifts of its input (the panorama's columns: a yaw rotation),
with the trunk run as few times as exactness allows: the rotation sweep at test, and the
plan's count of what it costs."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

POOL5_COLUMNS = 2 ** 5  # input columns per pool5 column: five 2 x 2 pools


def circular_period(net: nn.Module) -> int | None:
    """Columns by which a circular shift of the input moves the model's pool5 by exactly one
    column: the VGG with HCC, whose every convolution commutes with the shift and whose five
    2 x 2 pools each halve it (32); None for a model without that property."""
    from .zoo.vgg import VGG  # ResNet-20's strides and global pool give no such period

    return POOL5_COLUMNS if isinstance(net, VGG) and net.hcc else None


def _period(net: nn.Module, width: int) -> int | None:
    period = circular_period(net)
    return period if period is not None and width % period == 0 else None


class ShiftedFeatures:
    """``f(s)``: the model's pool5 with the input rolled by ``s`` columns. With a
    :func:`circular_period` p the trunk runs once per residue ``s % p`` and pool5 is rolled by
    ``s // p`` columns for the rest, which is exact, not an approximation (a test holds it
    against the full sweep); only the last residue is kept, so ask in residue order."""

    def __init__(self, net: nn.Module, x: torch.Tensor):
        self.net, self.x, self.period = net, x, _period(net, x.shape[-1])
        self._residue, self._features = None, None

    def __call__(self, s: int) -> torch.Tensor:
        if self.period is None:
            return self.net.forward_features(torch.roll(self.x, s, -1))
        r = s % self.period
        if r != self._residue:
            self._residue, self._features = r, self.net.forward_features(torch.roll(self.x, r, -1))
        return torch.roll(self._features, s // self.period, -1)


def shifted_outputs(net: nn.Module, x: torch.Tensor) -> Callable[[int], torch.Tensor]:
    """``out(s)``: the model's output for the input rolled by ``s`` columns. A member fusion
    shifts each member's features its own way (``shifted``); a model with a head on its pool5
    (``forward_features`` and ``classify``) shifts pool5; any other model runs whole."""
    if hasattr(net, "shifted"):
        return net.shifted(x)
    if hasattr(net, "forward_features") and hasattr(net, "classify"):
        features = ShiftedFeatures(net, x)
        return lambda s: net.classify(features(s))
    return lambda s: net(torch.roll(x, s, -1))


def sweep_order(shifts: list[int]) -> list[int]:
    """Indices of ``shifts`` grouped by residue modulo pool5's period, so that a
    :class:`ShiftedFeatures` runs its trunk once per residue."""
    return sorted(range(len(shifts)), key=lambda i: (shifts[i] % POOL5_COLUMNS, shifts[i]))


def trunk_passes(net: nn.Module, shifts: list[int], width: int) -> list[tuple[nn.Module, int]]:
    """The modules a sweep over ``shifts`` runs and how many passes of each: a member fusion's
    two members (one pass a shift, or one a residue for a circular member), or the model."""
    modules = list(net.members()) if hasattr(net, "shifted") else [net]
    return [(m, len(shifts) if (p := _period(m, width)) is None else len({s % p for s in shifts}))
            for m in modules]
