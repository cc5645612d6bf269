"""Rehearsal (``data.mix_synthetic=<share>``): a fine-tuning run on a few real scans draws that
share of every training batch from the simulator's scans, so that the head keeps the
categories the real scans lack. Fine-tuned on real scans alone, its bias moves to the
categories it sees: a simulator model fine-tuned on three of the four shared real scans
(none of them coast, forest or outdoor parking) forgets what it knew of those.

Which simulator scans: ``data.rehearse`` (preset, sim_seed, randomize, sensor of the embedded
world), by default the ``init_from`` model's own training data, read from its checkpoint."""

from __future__ import annotations

import math

import torch
from torch.utils.data import Sampler

from ..core.errors import ConfigError
from .synthetic.simulator import check_randomize

REHEARSE_KEYS = ("preset", "sim_seed", "randomize", "sensor")


def check_mix(share: float, source: str, rehearse: dict | None) -> tuple[float, dict | None]:
    """``data.mix_synthetic`` and ``data.rehearse``, checked: a share in [0, 1) of a run on
    real data, and what to rehearse when it is above 0."""
    share = float(share)
    if not 0.0 <= share < 1.0:
        raise ConfigError(f"data.mix_synthetic={share:g}: the share of each training batch drawn "
                          "from the simulator, in [0, 1)")
    if share == 0:
        return share, None
    if source == "synthetic":
        raise ConfigError("data.mix_synthetic mixes simulator scans into a run on real data "
                          "(data=labelled, recordings or mpo_sparse), not into data.source=synthetic")
    if not rehearse:
        raise ConfigError(f"data.mix_synthetic={share:g}: which simulator scans to rehearse? "
                          "start from a simulator model (init_from=<ckpt>: its own training "
                          "scans) or set data.rehearse={preset: small, sim_seed: 0}")
    rehearse = dict(rehearse)
    unknown = sorted(set(rehearse) - set(REHEARSE_KEYS))
    if unknown:
        raise ConfigError(f"data.rehearse.{unknown[0]}: not a key of it ({', '.join(REHEARSE_KEYS)})")
    return share, {"preset": rehearse.get("preset", "small"),
                   "sim_seed": int(rehearse.get("sim_seed", 0)),
                   "randomize": check_randomize(rehearse.get("randomize")) or None,  # all off: none
                   "sensor": rehearse.get("sensor")}


def parent_rehearsal(checkpoint: dict, where: str) -> dict:
    """What the ``init_from`` checkpoint trained on, as ``data.rehearse``; a parent that was
    not trained on the simulator is refused (its data may not be here)."""
    data = checkpoint.get("datamodule_hyper_parameters") or {}
    if data.get("source") != "synthetic" or data.get("world", "embedded") != "embedded":
        raise ConfigError(f"{where}: not trained on the embedded simulator (data.source="
                          f"{data.get('source')}), so data.mix_synthetic has nothing of its own "
                          "to rehearse: set data.rehearse={preset: small, sim_seed: 0}")
    return {k: data.get(k) for k in REHEARSE_KEYS if data.get(k) is not None}


class MixedBatches(Sampler):
    """Training batches of ``batch_size`` indices: ``real`` first (0..n_real-1), then the
    simulator's (n_real..n_real+n_sim-1). Each batch holds round(share x batch_size) simulator
    scans drawn at random; the rest are the real scans in a new order each epoch, drawn again
    (each view flipped and shifted anew) where fewer are left than a batch holds. An epoch is
    one pass over the real scans."""

    def __init__(self, n_real: int, n_sim: int, batch_size: int, share: float, seed: int = 0):
        if n_real < 1 or n_sim < 1:
            raise ConfigError(f"data.mix_synthetic: {n_real} real and {n_sim} simulator training "
                              "scans; both are needed")
        self.n_real, self.n_sim, self.seed, self.epoch = n_real, n_sim, seed, 0
        self.n_sim_batch = min(max(round(share * batch_size), 1), batch_size - 1)
        self.n_real_batch = batch_size - self.n_sim_batch

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return max(1, math.ceil(self.n_real / self.n_real_batch))

    def __iter__(self):
        g = torch.Generator().manual_seed(self.seed * 100_003 + self.epoch)
        self.epoch += 1  # a loader whose epoch nobody sets still draws anew
        order = torch.randperm(self.n_real, generator=g)
        for b in range(len(self)):
            real = order[b * self.n_real_batch:(b + 1) * self.n_real_batch]
            short = self.n_real_batch - len(real)
            if short:
                real = torch.cat([real, torch.randint(self.n_real, (short,), generator=g)])
            sim = self.n_real + torch.randint(self.n_sim, (self.n_sim_batch,), generator=g)
            yield torch.cat([real, sim]).tolist()
