"""How typical a member finds a scan: the Mahalanobis distance of its embedding (``embed``, the
features its head classifies: fc1 in the VGGs) to the nearest class mean of reference scans,
with one covariance shared by the classes (Lee et al., NeurIPS 2018), as a log, standardised
over the reference scans. A scan unlike the ones a member trained on scores high, and a member
that is wrong is more often on such a scan than one that is right, also where its softmax is
confident (docs/models.md measures it). The adaptive fusion's ``gate_typicality`` leans its
gate by the two members' scores, which its training scans cannot teach it: there both members
are typical and right."""

from __future__ import annotations

import torch
from torch import nn

SHRINK = 0.1  # of the covariance towards its mean variance: 128 dimensions from ~1,000 scans
ABSENT = 1e6  # the mean of a class with no reference scan: never the nearest


class Typicality(nn.Module):
    """Class means, the shared precision and the log distance's mean and std, as buffers (a
    checkpoint and an export carry them). Before :meth:`fit` every scan scores the same (a zero
precision puts it at distance 0), so the two members' scores cancel."""

    def __init__(self, num_classes: int, dim: int):
        super().__init__()
        self.register_buffer("means", torch.zeros(num_classes, dim))
        self.register_buffer("precision", torch.zeros(dim, dim))
        self.register_buffer("scale", torch.tensor([0.0, 1.0]))  # log d2's mean and std

    @torch.no_grad()
    def fit(self, z: torch.Tensor, y: torch.Tensor) -> None:
        z, y = z.double(), y.to(z.device)
        means = torch.full(self.means.shape, ABSENT, dtype=z.dtype, device=z.device)
        present = torch.unique(y)
        for c in present.tolist():
            means[c] = z[y == c].mean(0)
        r = z - means[y]
        cov = r.T @ r / max(len(z) - len(present), 1)
        eye = torch.eye(len(cov), dtype=cov.dtype, device=cov.device)
        cov = (1 - SHRINK) * cov + SHRINK * cov.diagonal().mean().clamp_min(1e-12) * eye
        self.means.copy_(means)
        self.precision.copy_(torch.linalg.inv(cov))
        d = self._log_d2(z.float())
        self.scale.copy_(torch.stack([d.mean(), d.std().clamp_min(1e-6)]))

    def _log_d2(self, z: torch.Tensor) -> torch.Tensor:
        diff = z.float()[:, None, :] - self.means[None]
        d2 = ((diff @ self.precision) * diff).sum(-1)
        return torch.log(d2.min(1).values.clamp_min(0) + 1e-6)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """The standardised log distance of each embedding (N,)."""
        return (self._log_d2(z) - self.scale[0]) / self.scale[1].clamp_min(1e-6)
