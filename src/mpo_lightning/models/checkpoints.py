"""Loading trained models: the network of a checkpoint (rebuilt from the hyper-parameters it
records) and the trained members of a fusion, checked for model, modality, fold and data."""

from __future__ import annotations

import collections
import contextlib
import logging
import pickle
import re
import typing
import zipfile
from pathlib import Path

import torch
from omegaconf import DictConfig, ListConfig
from omegaconf.base import ContainerMetadata, Metadata
from omegaconf.nodes import AnyNode, BooleanNode, BytesNode, FloatNode, IntegerNode, PathNode, StringNode
from torch import nn

from ..core.errors import CheckpointError, ConfigError

log = logging.getLogger(__name__)

# What our checkpoints hold besides tensors and plain containers: the hyper-parameters that
# Lightning saves as OmegaConf containers. Data classes only: unpickling them runs no code.
SAFE_GLOBALS = [DictConfig, ListConfig, ContainerMetadata, Metadata, AnyNode, StringNode,
                IntegerNode, FloatNode, BooleanNode, BytesNode, PathNode, typing.Any, dict,
                collections.defaultdict,
                list, int, float, str, bool]  # the element types a ListConfig's metadata names


@contextlib.contextmanager
def safe_loading():
    """PyTorch's weights-only unpickler, with our checkpoints' types allowed (Lightning's
    ``ckpt_path`` loads go through it too)."""
    with torch.serialization.safe_globals(SAFE_GLOBALS):
        yield


def read_checkpoint(path: str | Path, trust: bool = False) -> dict:
    """A checkpoint's contents, unpickled safely: one that wants anything beyond tensors,
    containers and our hyper-parameter types is refused (a pickle can run any code) unless
    ``trust``; a damaged one is refused naming the file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint")
    try:
        if trust:
            log.warning("%s: loaded with trust_checkpoint=true: the unsafe unpickler, which runs "
                        "whatever code the file holds", path)
            return torch.load(path, map_location="cpu", weights_only=False)
        with safe_loading():
            return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        wanted = re.search(r"GLOBAL (\S+)", str(exc)) or re.search(r"global: ([\w.]+)", str(exc))
        what = wanted.group(1) if wanted else str(exc).splitlines()[0][:200]
        raise CheckpointError(
            f"{path}: refused: loading it needs {what}, which no mpo_lightning checkpoint holds "
            "(unpickling it could run code); only if you trust its source: trust_checkpoint=true"
        ) from None
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile, ValueError) as exc:
        first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: damaged checkpoint, cannot be read ({first})") from None


def load_member(spec: dict, modality: str, trust: bool = False) -> nn.Module:
    """A trained uni-modal model from ``spec = {model, ckpt}``; says how to make a missing one."""
    path = Path(spec["ckpt"])
    if not path.is_file():
        hint = spec.get("make") or (f"python -m mpo_lightning.train model={spec.get('model')} "
                                    f"data.modality={modality}")
        raise ConfigError(f"model.members.{modality}.ckpt: {path} does not exist; train it first "
                          f"with `{hint}`")
    net, hp = load_checkpoint_model(path, trust or bool(spec.get("trust")))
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


def load_checkpoint_model(path: str | Path, trust: bool = False) -> tuple[nn.Module, dict]:
    """Rebuild the network of a PlaceClassifier checkpoint (its hyper-parameters name it)."""
    path = Path(path)
    ckpt = read_checkpoint(path, trust)
    for key in ("hyper_parameters", "state_dict"):
        if not isinstance(ckpt, dict) or key not in ckpt:
            raise CheckpointError(f"{path}: not a mpo_lightning checkpoint (no {key!r} in it)")
    hp = dict(ckpt["hyper_parameters"])
    state = {k.removeprefix("net."): v for k, v in ckpt["state_dict"].items() if k.startswith("net.")}
    for key in ("model_name", "class_names"):
        if not hp.get(key):
            raise CheckpointError(f"{path}: not a mpo_lightning checkpoint (no {key!r} in its "
                                  "hyper-parameters)")
    in_channels = hp.get("in_channels") or (2 if hp.get("modality") == "both" else 1)
    from . import create

    net = create(hp["model_name"], in_channels=in_channels, num_classes=len(hp["class_names"]),
                 **dict(hp.get("model_kwargs") or {}))
    net.load_state_dict(state)
    return net.eval(), hp
