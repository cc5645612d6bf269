"""Loading trained models: the network of a checkpoint (rebuilt from the hyper-parameters it
records) and the trained members of a fusion, checked for model, modality, fold and data."""

from __future__ import annotations

import logging
from pathlib import Path

import torch
from torch import nn

from ..core.errors import ConfigError

log = logging.getLogger(__name__)


def load_member(spec: dict, modality: str) -> nn.Module:
    """A trained uni-modal model from ``spec = {model, ckpt}``; says how to make a missing one."""
    path = Path(spec["ckpt"])
    if not path.is_file():
        hint = spec.get("make") or (f"python -m mpo_lightning.train model={spec.get('model')} "
                                    f"data.modality={modality}")
        raise ConfigError(f"model.members.{modality}.ckpt: {path} does not exist; train it first "
                          f"with `{hint}`")
    net, hp = load_checkpoint_model(path)
    if spec.get("model") and hp["model_name"] != spec["model"]:
        raise ConfigError(f"{path} holds a {hp['model_name']} model, but "
                          f"model.members.{modality}.model is {spec['model']}")
    if hp.get("modality") and hp["modality"] != modality:
        raise ConfigError(f"{path} was trained on {hp['modality']}, not {modality}")
    check_provenance(path, hp, modality, spec.get("fold"), spec.get("data_fingerprint"))
    return net


def check_provenance(path: Path, hp: dict, modality: str, fold: int | None,
                     data_fingerprint: str | None) -> None:
    """A member trained on another fold has seen this fold's test set; one trained on other
    data is not this dataset's model. Checkpoints from before these were recorded are let
    through with a warning."""
    for key, want in (("fold", fold), ("data_fingerprint", data_fingerprint)):
        if want is None:
            continue
        have = hp.get(key)
        if have is None or have == "":
            log.warning("%s records no %s: cannot check it against this run's (%s)", path, key, want)
        elif have != want:
            what = ("its training set held this fold's test scans" if key == "fold"
                    else "it was trained on another dataset or cache version")
            raise ConfigError(f"model.members.{modality}.ckpt: {path} was trained with {key}={have}, "
                              f"this run has {key}={want} ({what})")


def load_checkpoint_model(path: str | Path) -> tuple[nn.Module, dict]:
    """Rebuild the network of a PlaceClassifier checkpoint (its hyper-parameters name it)."""
    path = Path(path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
        hp = dict(ckpt["hyper_parameters"])
        state = {k.removeprefix("net."): v for k, v in ckpt["state_dict"].items()
                 if k.startswith("net.")}
    except Exception as exc:
        raise ConfigError(f"{path}: not a mpo_lightning checkpoint ({type(exc).__name__}: {exc})") from exc
    if not hp.get("model_name"):
        raise ConfigError(f"{path}: not a mpo_lightning checkpoint (no model name in it)")
    in_channels = hp.get("in_channels") or (2 if hp.get("modality") == "both" else 1)
    from . import create

    net = create(hp["model_name"], in_channels=in_channels, num_classes=len(hp["class_names"]),
                 **dict(hp.get("model_kwargs") or {}))
    net.load_state_dict(state)
    return net.eval(), hp
