"""What the adaptive fusion's gate learns from (``model.gate_data``), built before it trains.

The gate weighs the two members' probabilities by their pool5s, and it can only learn whom to
trust from scans on which one member is wrong. On the members' own training scans both are
nearly always right, so the paper's recipe (``train``) teaches it little; the fusion's
``gate_prior`` then keeps its weights near even unless the data says otherwise. ``val``
trains it on the validation set, which the members never trained on (it needs members trained
with ``data.val_split=set``). ``oof`` trains it on out-of-fold probabilities: the training
sets are split into ``gate_folds`` groups of whole scanning sets, and a fresh copy of each
member, trained with the member's own recipe (and as many optimiser steps) on the other
groups, scores each group (stacking: Wolpert 1992, Breiman 1996). A copy sees fewer sets than
its member, so where one modality needs more of them than the other, the copies misjudge
which member to trust (docs/models.md). The gate's input stays the paper's: the trained
members' pool5 of each scan.

The members run once over every gate scan (``gate_views`` views of it: the scan, then random
flips and shifts as training batches have, each corrupted by ``gate_corrupt``: scans the
members never fitted, on which one of them fails more often), and the gate trains on their
outputs, so an epoch of the gate costs no member pass. Those outputs travel as
:class:`GateInputs` batches, which :class:`~mpo_lightning.models.zoo.fusion.AdaptiveFusion`
takes in place of scans."""

from __future__ import annotations

import hashlib
import logging
import math
import time
from pathlib import Path
from typing import NamedTuple

import lightning as L
import numpy as np
import torch
from torch.utils.data import BatchSampler, DataLoader, Dataset, RandomSampler

from .. import CATEGORIES
from ..core.errors import ConfigError

log = logging.getLogger("mpo_lightning.train")

GATE_DATA = ("train", "val", "oof")
MODALITIES = ("depth", "reflectance")


class GateInputs(NamedTuple):
    """A batch of what the gate sees and what its loss weighs: each member's pool5 and the
    probabilities mixed (the members' own, or out-of-fold ones)."""

    depth: torch.Tensor
    reflectance: torch.Tensor
    p_depth: torch.Tensor
    p_reflectance: torch.Tensor


def check_gate_corrupt(spec: dict | None, gate_views: int) -> dict:
    """``model.gate_corrupt``: a ``data.augment`` spec for the gate's extra views (empty: off)."""
    from ..data.augment import check_augment

    spec = check_augment(spec, "model.gate_corrupt")
    if "sector_mix" in spec:
        raise ConfigError("model.gate_corrupt.sector_mix: mixes labels, which a view of one scan "
                          "cannot; the other options of data.augment apply")
    if spec and gate_views < 2:
        raise ConfigError(f"model.gate_corrupt: corrupts the views after the scan itself, but "
                          f"model.gate_views={gate_views}; set it to 2 or more")
    return spec


def check_gate_options(gate_data: str, gate_folds: int, gate_views: int) -> tuple[str, int, int]:
    if gate_data not in GATE_DATA:
        raise ConfigError(f"model.gate_data={gate_data!r}: choose train (the members' training "
                          "scans, the paper's), val (the validation set) or oof (out-of-fold)")
    if int(gate_folds) < 2:
        raise ConfigError(f"model.gate_folds={gate_folds}: oof cross-fits at least 2 groups of sets")
    if int(gate_views) < 1:
        raise ConfigError(f"model.gate_views={gate_views}: at least 1 (the scan itself)")
    return gate_data, int(gate_folds), int(gate_views)


def member_recipe(spec: dict, modality: str) -> dict:
    """How a member was trained, from its checkpoint: the model, its optimiser, how many epochs
    its ``best.ckpt`` had, and its data's batch size, augmentation and validation split."""
    from .checkpoints import read_checkpoint

    ckpt = read_checkpoint(spec["ckpt"], bool(spec.get("trust")))
    hp, data = dict(ckpt["hyper_parameters"]), dict(ckpt.get("datamodule_hyper_parameters") or {})
    where = f"model.members.{modality}.ckpt: {spec['ckpt']}"
    if hp.get("freeze") or data.get("target"):
        raise ConfigError(f"{where} was trained with {'freeze' if hp.get('freeze') else 'data.target'}"
                          ", which a cross-fitted copy (model.gate_data=oof) cannot repeat")
    return {"model_name": hp["model_name"], "model_kwargs": dict(hp.get("model_kwargs") or {}),
            "optim": {k: hp[k] for k in ("lr", "momentum", "weight_decay", "schedule", "label_smoothing",
                                                    "average_from")
                      if k in hp},
            "epochs": int(ckpt.get("epoch", 0)) + 1, "val_split": data.get("val_split"),
            "batch_size": int(data.get("batch_size") or 64), "path": str(spec["ckpt"])}


def views(x: torch.Tensor, n_views: int, seed: int, corrupt: dict | None = None) -> list[torch.Tensor]:
    """``n_views`` views of every scan: the scan itself, then random flips and circular
    shifts (seeded per view), as the training batches' augmentation draws them, each then
    corrupted by ``corrupt`` (a checked ``model.gate_corrupt`` spec, drawn per scan) where
    given: scans the members never fitted, on which one of them may fail."""
    from ..data.augment import domain_randomize, flip_and_shift

    out = [x]
    for v in range(1, n_views):
        g = torch.Generator().manual_seed(seed * 1009 + v)
        flip = torch.rand(len(x), generator=g) < 0.5
        shift = torch.randint(0, x.shape[-1], (len(x),), generator=g)
        xv = flip_and_shift(x, flip.to(x.device), shift.to(x.device))
        if corrupt:  # on the CPU, where the seeded generator lives
            xv = domain_randomize(xv.cpu().float(), corrupt, 0, 1, generator=g).to(x.device, x.dtype)
        out.append(xv)
    return out


@torch.no_grad()
def member_outputs(fusion, x: torch.Tensor, batch_size: int, bf16: bool = False) -> GateInputs:
    """The trained members' pool5 (float16) and probabilities on scans ``x`` (N, 2, H, W).
    The fusion is left in the mode it was in: Lightning's fit keeps a module's mode, and a
    gate left in eval mode would train without its dropout and prior."""
    parts = []
    was_training = fusion.training
    fusion.eval()
    try:
        for i in range(0, len(x), batch_size):
            xb = x[i:i + batch_size].float()
            with torch.autocast(xb.device.type, torch.bfloat16, enabled=bf16):
                fd, fr = fusion.member_features(xb)
                pd, pr = fusion.probs(fd, fr)
            parts.append((fd.half(), fr.half(), pd.float(), pr.float()))
    finally:
        fusion.train(was_training)
    return GateInputs(*(torch.cat(p) for p in zip(*parts)))


@torch.no_grad()
def scores(net, x: torch.Tensor, batch_size: int, bf16: bool = False) -> torch.Tensor:
    net.eval()
    out = []
    for i in range(0, len(x), batch_size):
        xb = x[i:i + batch_size].float()
        with torch.autocast(xb.device.type, torch.bfloat16, enabled=bf16):
            out.append(net(xb).float().softmax(-1))
    return torch.cat(out)


class _Scans(Dataset):
    def __init__(self, x: torch.Tensor, y: torch.Tensor):
        self.x, self.y = x, y

    def __len__(self) -> int:
        return len(self.y)

    def __getitem__(self, idx):
        idx = torch.as_tensor(idx, device=self.x.device)
        return self.x[idx].float(), self.y[idx]


class MemberData(L.LightningDataModule):
    """A cross-fitted member's training scans (one channel), augmented as ``base`` (the run's
    :class:`~mpo_lightning.data.datamodule.MPODataModule`) augments its training batches."""

    def __init__(self, base, x: torch.Tensor, y: torch.Tensor, channel: int, batch_size: int):
        super().__init__()
        self.base, self.data, self.channel, self.batch_size = base, _Scans(x, y), channel, batch_size

    def train_dataloader(self):
        lone = len(self.data) % self.batch_size == 1  # batch norm cannot take a batch of one
        return DataLoader(self.data, batch_size=None, sampler=BatchSampler(
            RandomSampler(self.data), self.batch_size, drop_last=lone))

    def on_after_batch_transfer(self, batch, dataloader_idx: int):
        x, y = batch
        return self.base.augment_batch(x, [self.channel]), y


def set_groups(sets: np.ndarray, k: int) -> list[np.ndarray]:
    """The scanning sets of the training scans in ``k`` groups (round robin over the sorted
    set ids): a group's scans are scored by members that never saw a scan of its sets."""
    ids = np.unique(sets)
    if len(ids) < k:
        raise ConfigError(f"model.gate_folds={k}: the training scans come from only {len(ids)} "
                          "scanning sets; cross-fitting needs a set per group at least")
    return [ids[g::k] for g in range(k)]


def cross_fit(recipes: dict, base, x: torch.Tensor, y: torch.Tensor, sets: np.ndarray,
              k: int, x_views: list[torch.Tensor], trainer_kwargs: dict, seed: int,
              callbacks=()) -> tuple[torch.Tensor, torch.Tensor]:
    """Out-of-fold probabilities of every view of every training scan, per member: for each
    group of sets, a fresh copy of the member trained on the other groups' scans scores the
    group's. Returns (p_depth, p_reflectance), each (views x N, classes)."""
    from ..callbacks.averaging import averaging
    from . import create
    from .module import PlaceClassifier

    groups = set_groups(sets, k)
    steps = {m: r["epochs"] * k / (k - 1) for m, r in recipes.items()}  # epochs of a copy
    out = {m: torch.zeros(len(x_views) * len(x), len(CATEGORIES)) for m in MODALITIES}
    bf16 = str(trainer_kwargs.get("precision", "")).startswith("bf16")
    for channel, modality in enumerate(MODALITIES):
        r = recipes[modality]
        for g, held in enumerate(groups):
            scored = np.isin(sets, held)
            start = time.perf_counter()
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(seed * 7919 + 31 * channel + g)
                net = create(r["model_name"], in_channels=1, num_classes=len(CATEGORIES),
                             **r["model_kwargs"])
                module = PlaceClassifier(net, **r["optim"], model_name=r["model_name"],
                                         modality=modality, in_channels=1)
                # as many optimiser steps as its member took: a copy sees (k - 1) / k of the
                # scans an epoch, and the quick profile's members are short of steps already
                trainer = L.Trainer(max_epochs=math.ceil(steps[modality]), logger=False,
                                    enable_checkpointing=False,
                                    enable_model_summary=False, enable_progress_bar=False,
                                    num_sanity_val_steps=0, limit_val_batches=0,
                                    callbacks=[*callbacks, *averaging(r["optim"].get("average_from"))],
                                    **trainer_kwargs)
                keep = torch.from_numpy(~scored)
                data = MemberData(base, x[keep][:, channel:channel + 1], y[keep], channel,
                                  r["batch_size"])
                trainer.fit(module, datamodule=data)
            held_idx = torch.from_numpy(np.flatnonzero(scored))
            for v, xv in enumerate(x_views):
                rows = v * len(x) + held_idx
                out[modality][rows] = scores(net.to(xv.device), xv[held_idx][:, channel:channel + 1],
                                             256, bf16).cpu()
            log.info("gate_data=oof: %s member %d/%d trained on %d scans (sets %s held out), "
                     "scored %d, in %.0f s", modality, g + 1, k, int(keep.sum()),
                     ",".join(map(str, held)), int(scored.sum()), time.perf_counter() - start)
    return out["depth"], out["reflectance"]


def summary(pd: torch.Tensor, pr: torch.Tensor, y: torch.Tensor) -> dict:
    """Each member's accuracy and mean confidence (its top probability) on these scans, and
    how often exactly one of the two is right (the scans a gate learns from)."""
    right = {m: p.argmax(1) == y for m, p in zip(MODALITIES, (pd, pr))}
    out = {m: {"acc": float(right[m].float().mean()), "confidence": float(p.max(1).values.mean())}
           for m, p in zip(MODALITIES, (pd, pr))}
    out["one_right"] = float((right["depth"] ^ right["reflectance"]).float().mean())
    out["n"] = len(y)
    return out


def _file_digest(path: str) -> str:
    h = hashlib.sha1()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


class GateDataModule(L.LightningDataModule):
    """The gate's training data (:class:`GateInputs` batches, shuffled) around the run's data
    module, whose validation and test scans the fusion sees whole."""

    def __init__(self, base, inputs: GateInputs, y: torch.Tensor, batch_size: int, info: dict,
                 reference: tuple[GateInputs, torch.Tensor] | None = None):
        super().__init__()
        self.base, self.inputs, self.y, self.batch_size, self.info = base, inputs, y, batch_size, info
        n = info.get("scans", len(y))
        # the scans each member's typicality is measured against: those it trained on (by
        # default the first view of the gate's, which are the members' training scans)
        self.reference = reference or (GateInputs(*(t[:n] for t in inputs)), y[:n])

    def prepare_data(self) -> None:
        if self.base is not None:
            self.base.prepare_data()

    def setup(self, stage: str | None = None) -> None:
        if self.base is not None:
            self.base.setup(stage)

    def train_dataloader(self):
        data = _GateRows(self.inputs, self.y)
        return DataLoader(data, batch_size=None,
                          sampler=BatchSampler(RandomSampler(data), self.batch_size, drop_last=False))

    def val_dataloader(self):
        return self.base.val_dataloader()

    def test_dataloader(self):
        return self.base.test_dataloader()

    def on_after_batch_transfer(self, batch, dataloader_idx: int):
        if isinstance(batch[0], GateInputs):
            return batch
        return self.base.on_after_batch_transfer(batch, dataloader_idx)


class _GateRows(Dataset):
    def __init__(self, inputs: GateInputs, y: torch.Tensor):
        self.inputs, self.y = inputs, y

    def __len__(self) -> int:
        return len(self.y)

    def __getitem__(self, idx):
        idx = torch.as_tensor(idx)
        return GateInputs(*(t[idx] for t in self.inputs)), self.y[idx]


def gate_datamodule(fusion, base, members: dict, run_dir: Path | None, trainer_kwargs: dict,
                    seed: int = 0) -> GateDataModule:
    """The gate's training data for ``fusion.gate_data``, from the run's set-up data module
    ``base`` (modality both) and the member specs (``model.members``). ``oof``'s probabilities
    are kept in ``run_dir/gate_oof.pt`` (atomically), so that a resumed run does not train
    its cross-fitted members again."""
    mode, bf16 = fusion.gate_data, str(trainer_kwargs.get("precision", "")).startswith("bf16")
    recipes = {m: member_recipe(members[m], m) for m in MODALITIES}
    split = "val" if mode == "val" else "train"
    if mode == "val":
        own = base.hparams.val_split
        trained = {m: r["val_split"] for m, r in recipes.items() if r["val_split"] != "set"}
        if own != "set" or trained:
            m, v = next(iter(trained.items())) if trained else ("", own)
            what = (f"the {m} member was trained with data.val_split={v}, so the validation set "
                    f"held its training scans" if trained else f"data.val_split={own} gives no "
                    "whole set the members never trained on")
            raise ConfigError(f"model.gate_data=val: {what}; train the members and this run with "
                              "data.val_split=set, or use model.gate_data=oof")
    x, y = base.tensors(split)
    if len(y) == 0:
        raise ConfigError(f"model.gate_data={mode}: the fold has no {split} scans")
    x_views = views(x, fusion.gate_views, seed, fusion.gate_corrupt)
    inputs = [member_outputs(fusion, xv, int(base.hparams.eval_batch_size), bf16) for xv in x_views]
    inputs = GateInputs(*(torch.cat(p) for p in zip(*inputs)))
    yv = y.repeat(len(x_views)).cpu()
    info = {"data": mode, "views": len(x_views), "scans": len(y)}
    if fusion.gate_corrupt:
        info["corrupt"] = dict(fusion.gate_corrupt)
        n = len(y)
        info["corrupted_views"] = summary(inputs.p_depth[n:], inputs.p_reflectance[n:], yv[n:])
    if mode == "oof":
        info["folds"] = fusion.gate_folds
        info["members_own"] = summary(inputs.p_depth, inputs.p_reflectance, yv)
        pd, pr = _oof(fusion, recipes, base, x, y, x_views, trainer_kwargs, seed, run_dir)
        inputs = inputs._replace(p_depth=pd, p_reflectance=pr)
    info["train"] = summary(inputs.p_depth, inputs.p_reflectance, yv)
    reference = None
    if mode == "val" and getattr(fusion, "typicality", None) is not None:
        # typicality asks how unlike the scans a member trained on: not the validation set's
        xt, yt = base.tensors("train")
        ref = member_outputs(fusion, xt, int(base.hparams.eval_batch_size), bf16)
        reference = (GateInputs(*(t.cpu() for t in ref)), yt.cpu())
        info["typicality_reference"] = {"split": "train", "scans": len(yt)}
    log.info("gate_data=%s: the gate trains on %d scans x %d views; depth %.1f %% right, "
             "reflectance %.1f %%, exactly one right on %.1f %%", mode, len(y), len(x_views),
             100 * info["train"]["depth"]["acc"], 100 * info["train"]["reflectance"]["acc"],
             100 * info["train"]["one_right"])
    batch = int(base.hparams.batch_size)
    return GateDataModule(base, GateInputs(*(t.cpu() for t in inputs)), yv, batch, info, reference)


def _oof(fusion, recipes, base, x, y, x_views, trainer_kwargs, seed, run_dir):
    from ..core.io import atomic_torch_save

    key = {"members": {m: _file_digest(r["path"]) for m, r in recipes.items()},
           "folds": fusion.gate_folds, "views": len(x_views), "seed": seed, "n": len(y),
           "fingerprint": base.fingerprint(), "fold": int(base.hparams.fold)}
    cache = Path(run_dir) / "gate_oof.pt" if run_dir else None
    if cache is not None and cache.is_file():
        kept = torch.load(cache, weights_only=True)
        if kept.get("key") == key:
            log.info("gate_data=oof: the out-of-fold probabilities of %s (same members and "
                     "split)", cache)
            return kept["p_depth"], kept["p_reflectance"]
    pd, pr = cross_fit(recipes, base, x, y, base.sets["train"], fusion.gate_folds,
                       x_views, trainer_kwargs, seed)
    if cache is not None:
        atomic_torch_save({"key": key, "p_depth": pd, "p_reflectance": pr}, cache)
    return pd, pr
