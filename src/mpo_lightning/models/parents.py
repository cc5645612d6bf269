"""``train init_from=<ckpt>``: a run that starts from another run's weights (a simulator model
fine-tuned on a robot's own labelled scans), and ``freeze=features``: only the head trains."""

from __future__ import annotations

from pathlib import Path

from torch import nn

from ..core.errors import ConfigError

FREEZE = ("features",)


def read_parent(path: str | Path, trust: bool = False) -> dict:
    """The parent checkpoint (safely unpickled, as predict reads one) and what identifies it:
    ``{"path", "config_key", "checkpoint"}``."""
    from .checkpoints import read_checkpoint

    if not Path(path).is_file():
        raise ConfigError(f"init_from={path}: no such checkpoint")
    ckpt = read_checkpoint(path, trust)
    if "hyper_parameters" not in ckpt or "state_dict" not in ckpt:
        raise ConfigError(f"init_from={path}: not a checkpoint of ours (no hyper-parameters)")
    return {"path": str(Path(path).resolve()), "config_key": ckpt.get("config_key"), "checkpoint": ckpt}


def load_parent(net: nn.Module, parent: dict, model_name: str, width, in_channels: int) -> None:
    """``parent``'s weights into ``net``; a parent of another model, width or input channels
    is refused in one line that says which."""
    hp = parent["checkpoint"]["hyper_parameters"]
    where = f"init_from={parent['path']}"
    if hp.get("model_name") != model_name:
        raise ConfigError(f"{where}: a {hp.get('model_name')} checkpoint, but model={model_name}")
    theirs = (hp.get("model_kwargs") or {}).get("width", 1.0)
    if width is not None and float(theirs) != float(width):
        raise ConfigError(f"{where}: width {theirs:g}, but this run's model.width is {float(width):g}")
    if int(hp.get("in_channels", 1)) != in_channels:
        raise ConfigError(f"{where}: {hp.get('in_channels')} input channel(s) ({hp.get('modality')}), "
                          f"but data.modality gives {in_channels}")
    state = {k[len("net."):]: v for k, v in parent["checkpoint"]["state_dict"].items()
             if k.startswith("net.")}
    missing, unexpected = net.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise ConfigError(f"{where}: its weights do not fit this {model_name} "
                          f"({len(missing)} missing, {len(unexpected)} unexpected, e.g. "
                          f"{(missing or unexpected)[0]})")


def frozen_features(net: nn.Module, freeze: str | None) -> list[nn.Module]:
    """``freeze=features``: every convolution and its batch norm stops training (no gradient,
    running statistics kept: the module returns them to be held in eval mode); the fully
    connected head (and a fusion's gate) trains. None: nothing frozen."""
    if freeze in (None, "none"):
        return []
    if freeze not in FREEZE:
        raise ConfigError(f"freeze={freeze}: features (only the head trains) or null")
    frozen = [m for m in net.modules() if isinstance(m, (nn.Conv2d, nn.BatchNorm2d))]
    for m in frozen:
        for p in m.parameters(recurse=False):
            p.requires_grad_(False)
    return [m for m in frozen if isinstance(m, nn.BatchNorm2d)]
