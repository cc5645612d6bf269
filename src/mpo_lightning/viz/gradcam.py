"""Grad-CAM with Captum (``LayerGradCam``) for every model of the zoo, one map per stream."""

from __future__ import annotations

import contextlib

import numpy as np
import torch
import torch.nn.functional as F
from captum.attr import LayerAttribution, LayerGradCam
from torch import nn

from ..core.errors import ConfigError

EPS = 1e-8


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


FULL = "input"  # maps upsampled to the input's size


def gradcam_pair(net: nn.Module, x: torch.Tensor, target: torch.Tensor, layer: str = "pool5",
                 size: str | None = FULL) -> dict[str, tuple[torch.Tensor, torch.Tensor]]:
    """Per stream, (ReLU'd, signed) maps (N, H, W) for class ``target``, unnormalised: the
    paper's Grad-CAM, ReLU(sum_k alpha_k A_k), and the sum itself, from one backward pass;
    upsampled to the input (circularly), or at the layer's own resolution (``size=None``:
    upsampling is linear, so an average taken there and upsampled is the same map)."""
    out = {}
    with attribution_mode(net):
        x = x.detach().clone().float()  # normal tensors, not inference tensors
        target = target.detach().clone() if torch.is_tensor(target) else target
        for stream, module in gradcam_layers(net, layer).items():
            cam = LayerGradCam(net, module).attribute(x, target=target, relu_attributions=False)
            cam = cam.detach()
            if size is None:
                out[stream] = (cam.clamp_min(0)[:, 0], cam[:, 0])
            else:
                out[stream] = (upsample_circular(cam.clamp_min(0), x.shape[-2:])[:, 0],
                               upsample_circular(cam, x.shape[-2:])[:, 0])
    return out


def gradcam(net: nn.Module, x: torch.Tensor, target: torch.Tensor, layer: str = "pool5",
            signed: bool = False, size: str | None = FULL) -> dict[str, torch.Tensor]:
    """Raw (unnormalised) maps (N, H, W) per stream for class ``target``: non-negative as in
    the paper, or ``signed`` (negative where the features argue against the class)."""
    return {s: pair[1 if signed else 0]
            for s, pair in gradcam_pair(net, x, target, layer, size).items()}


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


def spread_examples(labels: torch.Tensor, k: int, per_class: int) -> list[tuple[int, int]]:
    """(class, index) of ``per_class`` images of each class, evenly spread over the class's
    images in ``labels`` (a set's scans come in time order: far apart, not neighbouring frames)."""
    out = []
    for c in range(k):
        idx = torch.nonzero(labels == c).flatten().cpu().numpy()
        if len(idx):
            picks = np.unique(np.linspace(0, len(idx) - 1, min(per_class, len(idx))).round().astype(int))
            out += [(c, int(idx[p])) for p in picks]
    return out


def middle_examples(labels: torch.Tensor, k: int) -> list[tuple[int, int]]:
    """(class, index) of the middle scan of each class in ``labels``' order: the figures'
    fixed examples. A rule of the split alone, so every model of a fold shows the same scans."""
    out = []
    for c in range(k):
        idx = torch.nonzero(labels == c).flatten()
        if len(idx):
            out.append((c, int(idx[len(idx) // 2])))
    return out


def rotated_maps(net: nn.Module, scans: torch.Tensor, layer: str = "pool5",
                 quarters: int = 4) -> tuple[list[int], torch.Tensor, dict[str, torch.Tensor]]:
    """Each scan rolled by 0, 1/4, 1/2 and 3/4 of a turn: the column shifts, the predicted
    classes (N, 4) and the ReLU'd Grad-CAM of the predicted class per stream (N, 4, h, w), at
    the layer's resolution."""
    w = scans.shape[-1]
    shifts = [q * w // quarters for q in range(quarters)]
    rolled = torch.cat([torch.roll(scans, s, -1) for s in shifts])  # shift-major
    with attribution_mode(net), torch.no_grad():
        pred = net(rolled.float()).argmax(1)
    maps = gradcam(net, rolled, pred, layer, size=None)
    n = len(scans)
    return shifts, pred.reshape(quarters, n).T, {
        s: m.reshape(quarters, n, *m.shape[1:]).transpose(0, 1) for s, m in maps.items()}


def class_maps(net: nn.Module, batches, k: int, layer: str = "pool5",
               wanted: list[tuple[int, int]] = (), device=None, size: str | None = FULL) -> dict:
    """Sums over the correctly classified images of each class of the ReLU'd and signed maps
    (at ``size``, see :func:`gradcam_pair`) and of the zero-evidence scores, their counts, and
    the ``wanted`` (class, index) examples as (image, predicted class, ReLU'd map per stream)."""
    device = device or next(net.parameters()).device
    streams = list(gradcam_layers(net, layer))
    relu: dict = {}
    signed: dict = {}
    out = {"relu": relu, "signed": signed,
           "zero_scores": torch.zeros(k, k, device=device), "counts": torch.zeros(k, device=device),
           "examples": {c: [] for c in range(k)}}
    offset = 0
    for x, y in batches:
        x, y = x.to(device), y.to(device)
        pairs = gradcam_pair(net, x, y, layer, size)  # w.r.t. the true class
        with torch.inference_mode():
            pred = net(x.float()).argmax(1)
        ok = pred == y
        for s in streams:
            for total, m in ((relu, pairs[s][0]), (signed, pairs[s][1])):
                if s not in total:
                    total[s] = torch.zeros(k, *m.shape[1:], device=device)
                total[s].index_add_(0, y[ok], m[ok])
        if ok.any():
            out["zero_scores"].index_add_(0, y[ok], zero_feature_logits(net, x[ok], layer))
        out["counts"] += torch.bincount(y[ok], minlength=k).float()
        for c, g in wanted:  # a few examples: a loop over them, not over the samples
            if offset <= g < offset + len(y):
                j = g - offset
                out["examples"][c].append((x[j].cpu(), int(pred[j]),
                                           {s: pairs[s][0][j].cpu() for s in streams}))
        offset += len(y)
    return out


def upsampled(maps: dict, size: tuple[int, int]) -> dict:
    """:func:`class_maps`' sums taken at the layer's resolution, upsampled to ``size``
    (circularly, as :func:`gradcam_pair` does: linear, so the same as summing upsampled maps)."""
    def up(m: torch.Tensor) -> torch.Tensor:
        return upsample_circular(m[:, None], size)[:, 0]

    return {**maps, "relu": {s: up(m) for s, m in maps["relu"].items()},
            "signed": {s: up(m) for s, m in maps["signed"].items()}}


def to_json(maps: dict, names: list[str], layer: str) -> dict:
    """:func:`class_maps`' sums (at the layer's resolution) as a run's figure data."""
    return {"layer": layer, "classes": list(names), "counts": maps["counts"].cpu().tolist(),
            "relu_sum": {s: m.cpu().tolist() for s, m in maps["relu"].items()},
            "signed_sum": {s: m.cpu().tolist() for s, m in maps["signed"].items()},
            "zero_scores_sum": maps["zero_scores"].cpu().tolist()}


def from_json(data: dict) -> dict:
    """:func:`to_json`'s sums back as tensors, as :func:`class_maps` returns them."""
    return {"relu": {s: torch.tensor(m) for s, m in data["relu_sum"].items()},
            "signed": {s: torch.tensor(m) for s, m in data["signed_sum"].items()},
            "counts": torch.tensor(data["counts"]), "zero_scores": torch.tensor(data["zero_scores_sum"])}


def class_averages(maps: dict, names: list[str]) -> tuple[dict, dict, dict]:
    """From :func:`class_maps`' sums: the ReLU'd averages on one scale for all maps ([0, 1]),
    the signed ones on [-1, 1], and the per-category summary (see :func:`summary`)."""
    n = maps["counts"].clamp_min(1)
    relu = {s: (m / n[:, None, None]).cpu().numpy() for s, m in maps["relu"].items()}
    scale = max(float(a.max()) for a in relu.values()) + EPS
    relu = {s: a / scale for s, a in relu.items()}
    signed = {s: (m / n[:, None, None]).cpu().numpy() for s, m in maps["signed"].items()}
    scale = max(float(np.abs(a).max()) for a in signed.values()) + EPS
    signed = {s: a / scale for s, a in signed.items()}
    return relu, signed, summary(names, maps["counts"], relu, signed,
                                 (maps["zero_scores"] / n[:, None]).cpu())


def summary(names, counts, averages, signed, zero_scores) -> dict:
    """Per category: the correct images averaged, the ReLU'd and signed maps' extent, and the
    score the class gets with zero evidence at the layer (its rank among the classes)."""
    out = {}
    for c, name in enumerate(names):
        out[name] = {"correct": int(counts[c]),
                     "relu_max": {s: float(a[c].max()) for s, a in averages.items()},
                     "signed_mean": {s: float(a[c].mean()) for s, a in signed.items()},
                     "signed_positive_share": {s: float((a[c] > 0).mean()) for s, a in signed.items()},
                     "zero_evidence_score": float(zero_scores[c, c]),
                     "zero_evidence_top": bool(int(counts[c]) and int(zero_scores[c].argmax()) == c)}
    return out


