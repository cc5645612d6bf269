"""Deep CORAL (Sun and Saenko, 2016): the squared Frobenius distance between the feature
covariances of a source and a target batch, ÷ 4 d². ``data.target`` turns it on: each training
step then also forwards a batch of unlabelled target scans and adds ``data.target_weight`` x this
loss on fc1's features, so that the simulator's features move towards the real sensor's."""

from __future__ import annotations

import torch


def coral_loss(source: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(n, d) and (m, d) features -> ||cov(source) - cov(target)||_F² / (4 d²), covariances
    with the unbiased (n - 1) normalisation, as the paper's."""
    d = source.shape[1]
    diff = torch.cov(source.float().T) - torch.cov(target.float().T)
    return (diff * diff).sum() / (4 * d * d)
