"""The paper's four ways to fuse depth and reflectance (input N x 2 x 32 x 384, channel 0 =
depth, 1 = reflectance): early fusion, late fusion, softmax average, adaptive fusion."""

from __future__ import annotations

import torch
from torch import nn

from ...core.errors import ConfigError
from ..registry import BOTH, model_spec, register_model
from .vgg import VGG

GATE_INPUTS = ("pool5", "probs", "probs+typicality")  # model.gate_input


@register_model(modalities=BOTH)
def early_fusion(in_channels: int = 2, num_classes: int = 6, base: str = "vgg", **kw) -> VGG:
    """The uni-modal network (any VGG variant) on the 2-channel stack, trained end to end."""
    return model_spec(base).builder(in_channels=in_channels, num_classes=num_classes, **kw)


class LateFusion(nn.Module):
    """Two convolution streams up to pool5, one per modality, joined in shared fc1 / fc2."""

    def __init__(self, in_channels: int = 2, num_classes: int = 6, base: str = "vgg",
                 width: float = 1.0, fc_units: int = 128, dropout: float = 0.5, **kw):
        super().__init__()
        streams = [model_spec(base).builder(in_channels=1, num_classes=num_classes, width=width, **kw)
                   for _ in range(2)]
        self.depth, self.reflectance = (s.features for s in streams)
        self.rwmp_layer = streams[0].rwmp_layer
        fc_in = 2 * streams[0].fc1[0].in_features
        self.fc1 = nn.Sequential(nn.Linear(fc_in, fc_units, bias=False), nn.BatchNorm1d(fc_units),
                                 nn.ReLU(inplace=True))
        self.drop = nn.Dropout(dropout)
        self.fc2 = nn.Linear(fc_units, num_classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        fd = torch.flatten(self.rwmp_layer(self.depth(x[:, 0:1])), 1)
        fr = torch.flatten(self.rwmp_layer(self.reflectance(x[:, 1:2])), 1)
        return self.fc2(self.drop(self.fc1(torch.cat([fd, fr], 1))))

    def gradcam_layers(self, layer: str = "pool5") -> dict[str, nn.Module]:
        return {"depth": getattr(self.depth, layer), "reflectance": getattr(self.reflectance, layer)}


@register_model(modalities=BOTH)
def late_fusion(**kw) -> LateFusion:
    return LateFusion(**kw)


class _FrozenPair(nn.Module):
    """Two trained uni-modal models, frozen and kept in eval mode, each a trunk
    (``forward_features``, its pool5) and a head on it (``classify``): the fusion ``combine``s
    the two pool5s, so each trunk runs once a scan, and a rotation sweep shifts each member's
    pool5 its own way (:meth:`shifted`)."""

    def __init__(self, depth: nn.Module, reflectance: nn.Module):
        super().__init__()
        for name, m in (("depth", depth), ("reflectance", reflectance)):
            if not (hasattr(m, "forward_features") and hasattr(m, "classify")):
                raise ConfigError(f"model.members.{name}: {type(self).__name__} needs a member "
                                  f"with forward_features (its pool5) and classify (the head on "
                                  f"it); {type(m).__name__} lacks one")
        self.depth_model, self.reflectance_model = depth, reflectance
        for p in self.members().parameters():
            p.requires_grad_(False)
        self.members().eval()  # from the start: a probe in train mode would move their BN statistics

    def members(self) -> nn.ModuleList:
        return nn.ModuleList([self.depth_model, self.reflectance_model])

    def train(self, mode: bool = True):
        super().train(mode)
        self.members().eval()  # BN statistics and dropout of trained members stay fixed
        return self

    def gradcam_layers(self, layer: str = "pool5") -> dict[str, nn.Module]:
        return {"depth": self.depth_model.gradcam_layers(layer)[""],
                "reflectance": self.reflectance_model.gradcam_layers(layer)[""]}

    def member_features(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return (self.depth_model.forward_features(x[:, 0:1]),
                self.reflectance_model.forward_features(x[:, 1:2]))

    def probs(self, fd: torch.Tensor, fr: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return (self.depth_model.classify(fd).float().softmax(-1),
                self.reflectance_model.classify(fr).float().softmax(-1))

    def combine(self, fd: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.combine(*self.member_features(x))

    def shifted(self, x: torch.Tensor):
        """``out(s)`` for the input rolled by ``s`` columns: each member's pool5 shifted as
        :class:`~mpo_lightning.models.shifts.ShiftedFeatures` does (the HCC member's trunk
        once per residue modulo 32, the other's once a shift)."""
        from ..shifts import ShiftedFeatures

        fd = ShiftedFeatures(self.depth_model, x[:, 0:1])
        fr = ShiftedFeatures(self.reflectance_model, x[:, 1:2])
        return lambda s: self.combine(fd(s), fr(s))


@register_model("softmax_average", modalities=BOTH, needs_members=True, log_probs=True)
class SoftmaxAverage(_FrozenPair):
    """P(x) = (f_d(x_d) + f_r(x_r)) / 2. Returns log P, so argmax and cross-entropy apply."""

    def combine(self, fd: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        pd, pr = self.probs(fd, fr)
        return torch.log((pd + pr) / 2 + 1e-12)


@register_model("adaptive_fusion", modalities=BOTH, needs_members=True, log_probs=True,
                gate_weights=True)
class AdaptiveFusion(_FrozenPair):
    """P(x) = w_d f_d(x_d) + w_r f_r(x_r), (w_d, w_r) = g(pool5_d, pool5_r) (Mees et al. 2016).
    Only the gate trains; returning log P makes cross-entropy the negative log of the weighted
    probability of the correct label. What it trains on (``gate_data``: the members' training
    scans, the validation set, or out-of-fold probabilities) is built before it trains, as
    :class:`~mpo_lightning.models.gate_data.GateInputs` (the members' outputs, which
    :meth:`forward` takes in place of scans): see :mod:`~mpo_lightning.models.gate_data`.
    ``gate_typicality`` (beta, 0: off, the paper's) adds, out of training, beta (s_d - s_r) to
    the gate's log-odds of reflectance, s each member's typicality score on the scan
    (:mod:`~mpo_lightning.models.typicality`, fitted on the members' training scans before it
    trains).
    ``gate_input`` is what the gate reads: ``pool5`` (the paper's), ``probs`` (the members'
    log-probabilities, stacking's level-1 input: Wolpert 1992) or ``probs+typicality`` (also
    both typicality scores, so that the gate learns the lean from its corrupted views).
    ``gate_shrink`` (lambda, 1: off) takes the weights, out of training, to
    1/2 + lambda (w - 1/2): towards softmax average's even weights, their ranking kept (the
    forecast-combination remedy for weights estimated from few telling samples)."""

    def __init__(self, depth: nn.Module, reflectance: nn.Module, hidden: int = 128,
                 dropout: float = 0.5, gate_data: str = "train", gate_folds: int = 2,
                 gate_views: int = 1, gate_prior: float = 0.0, gate_typicality: float = 0.0,
                 gate_corrupt: dict | None = None, gate_input: str = "pool5",
                 gate_shrink: float = 1.0):
        super().__init__(depth, reflectance)
        from ..gate_data import check_gate_corrupt, check_gate_options

        self.gate_data, self.gate_folds, self.gate_views = check_gate_options(gate_data, gate_folds,
                                                                              gate_views)
        self.gate_corrupt = check_gate_corrupt(gate_corrupt, self.gate_views)
        if float(gate_prior) < 0:
            raise ConfigError(f"model.gate_prior={gate_prior}: a weight >= 0")
        self.gate_prior = float(gate_prior)
        self.gate_typicality = float(gate_typicality)
        if self.gate_typicality < 0:
            raise ConfigError(f"model.gate_typicality={gate_typicality}: a weight >= 0 (0: off)")
        if gate_input not in GATE_INPUTS:
            raise ConfigError(f"model.gate_input={gate_input!r}: choose " + ", ".join(GATE_INPUTS))
        if gate_input == "probs+typicality" and self.gate_typicality:
            raise ConfigError(f"model.gate_input={gate_input} reads the typicality scores, so "
                              f"model.gate_typicality={gate_typicality} would add them twice; "
                              "set it to 0")
        self.gate_input = gate_input
        if not 0 < float(gate_shrink) <= 1:
            raise ConfigError(f"model.gate_shrink={gate_shrink}: in (0, 1] (1: off; 0 would be "
                              "model=softmax_average)")
        self.gate_shrink = float(gate_shrink)
        self._live_weights: torch.Tensor | None = None
        with torch.no_grad():
            probe = torch.zeros(1, 1, 32, 384)
            pool5 = [m.forward_features(probe) for m in (depth, reflectance)]
            n_classes = depth.classify(pool5[0]).shape[1]
        n_in = {"pool5": sum(f.numel() for f in pool5), "probs": 2 * n_classes,
                "probs+typicality": 2 * n_classes + 2}[gate_input]
        self.gate = nn.Sequential(nn.Linear(n_in, hidden), nn.ReLU(inplace=True),
                                  nn.Dropout(dropout), nn.Linear(hidden, 2))
        reads_typicality = self.gate_typicality or gate_input == "probs+typicality"
        self.typicality = self._typicality(probe) if reads_typicality else None
        self.last_weights: torch.Tensor | None = None
        self.last_typicality: torch.Tensor | None = None  # (N, 2) of the last scored batch
        self.last_probs: tuple[torch.Tensor, torch.Tensor] | None = None

    def _typicality(self, probe: torch.Tensor) -> nn.ModuleList:
        from ..typicality import Typicality

        out = []
        for name, m in (("depth", self.depth_model), ("reflectance", self.reflectance_model)):
            if not hasattr(m, "embed"):
                raise ConfigError(f"model.gate_typicality: the {name} member "
                                  f"({type(m).__name__}) has no embed (the features its head "
                                  "classifies) to measure typicality in")
            with torch.no_grad():
                f = m.forward_features(probe)
                out.append(Typicality(m.classify(f).shape[1], m.embed(f).shape[1]))
        return nn.ModuleList(out)

    @torch.no_grad()
    def fit_typicality(self, inputs, y: torch.Tensor) -> None:
        """Each member's class means and covariance on its training scans (``inputs``:
        :class:`~mpo_lightning.models.gate_data.GateInputs` of their first view)."""
        for t, m, f in zip(self.typicality, (self.depth_model, self.reflectance_model),
                           (inputs.depth, inputs.reflectance)):
            z = torch.cat([m.embed(f[i:i + 512].float()) for i in range(0, len(f), 512)])
            t.fit(z, y)

    def typicality_scores(self, fd: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        """(N, 2): each member's standardised log Mahalanobis distance (high: atypical)."""
        return torch.stack([t(m.embed(f.float())) for t, m, f in zip(
            self.typicality, (self.depth_model, self.reflectance_model), (fd, fr))], 1)

    def weights(self, x: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            fd, fr = self.member_features(x)
            pd, pr = self.probs(fd, fr)
        return self._gate(fd, fr, pd, pr)

    def gate_features(self, fd: torch.Tensor, fr: torch.Tensor, pd: torch.Tensor,
                      pr: torch.Tensor) -> torch.Tensor:
        """What the gate reads (``gate_input``), from the members' pool5 and probabilities."""
        # detached: no gradient reaches the members through the gate (nor Grad-CAM's pool5).
        # Cast before cat: autocast's cat refuses the gate data's float16 pool5 beside bf16.
        if self.gate_input == "pool5":
            return torch.cat([torch.flatten(fd.detach(), 1).float(),
                              torch.flatten(fr.detach(), 1).float()], 1)
        parts = [torch.log(pd.detach().float() + 1e-6), torch.log(pr.detach().float() + 1e-6)]
        if self.gate_input == "probs+typicality":
            s = self.typicality_scores(fd.detach(), fr.detach())
            if not self.training and not torch.compiler.is_exporting():
                self.last_typicality = s.detach()
            parts.append(s)
        return torch.cat(parts, 1)

    def _gate(self, fd: torch.Tensor, fr: torch.Tensor, pd: torch.Tensor,
              pr: torch.Tensor) -> torch.Tensor:
        # The gate is small: run it in fp32 so that (w_d, w_r) sums to 1 under bf16 autocast.
        with torch.autocast(fd.device.type, enabled=False):
            logits = self.lean(self.gate(self.gate_features(fd, fr, pd, pr)), fd, fr)
            return self.shrink(logits.softmax(-1))

    def shrink(self, w: torch.Tensor) -> torch.Tensor:
        """``gate_shrink``, out of training only: the gate learns its weights unshrunk."""
        if self.training or self.gate_shrink == 1:
            return w
        return 0.5 + self.gate_shrink * (w - 0.5)

    def lean(self, logits: torch.Tensor, fd: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        """The gate's logits leaned by ``gate_typicality``, out of training only: on its own
        training scans both members are typical, and the gate could learn only to undo it."""
        if self.typicality is None or self.training or not self.gate_typicality:
            return logits
        s = self.typicality_scores(fd.detach(), fr.detach())
        if not torch.compiler.is_exporting():
            self.last_typicality = s.detach()
        lean = self.gate_typicality / 2 * (s[:, 0] - s[:, 1])
        return logits + torch.stack([-lean, lean], 1)

    def mix(self, w: torch.Tensor, pd: torch.Tensor, pr: torch.Tensor) -> torch.Tensor:
        """log(w_d p_d + w_r p_r), leaving ``w`` and the members' ``p`` for the callbacks."""
        if not torch.compiler.is_exporting():  # the exported graph returns P only
            self.last_weights = w.detach()
            self.last_probs = (pd.detach(), pr.detach())
            self._live_weights = w if self.training else None
        return torch.log(w[:, 0:1] * pd + w[:, 1:2] * pr + 1e-12)

    def penalty(self) -> torch.Tensor | float:
        """``gate_prior`` x the mean KL divergence of the last training batch's weights from
        (1/2, 1/2): a pull towards softmax average's even weights, which only scans where
        one member is the better must outweigh (0 when off or not training)."""
        w = self._live_weights
        if not self.gate_prior or w is None:
            return 0.0
        return self.gate_prior * (w * torch.log(2 * w + 1e-12)).sum(1).mean()

    def combine(self, fd: torch.Tensor, fr: torch.Tensor) -> torch.Tensor:
        pd, pr = self.probs(fd, fr)
        return self.mix(self._gate(fd, fr, pd, pr), pd, pr)

    def forward(self, x):
        from ..gate_data import GateInputs

        if isinstance(x, GateInputs):  # the gate's training batches: the members' outputs
            pd, pr = x.p_depth.float(), x.p_reflectance.float()
            return self.mix(self._gate(x.depth, x.reflectance, pd, pr), pd, pr)
        return super().forward(x)
