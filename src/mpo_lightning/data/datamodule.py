"""LightningDataModule of one fold and one modality of a cached MPO dataset."""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import (
    BatchSampler,
    DataLoader,
    Dataset,
    DistributedSampler,
    RandomSampler,
    SequentialSampler,
)

from .. import CATEGORIES, MODALITIES
from ..core.errors import ConfigError, ScanError
from .augment import check_augment, domain_randomize, random_flip_shift, sector_mix
from .cache import load_cache
from .folds import fold_split
from .ingestion import cache_without_source, ingest, ingest_spans, scans_fingerprint, spans_fingerprint
from .inputs import CHANNELS, check_reflectance, rank_reflectance
from .io import check_intensity_scale
from .labelled import ingest_labelled, labelled_fingerprint
from .layout import list_dataset
from .rehearsal import MixedBatches, check_mix
from .sensors import make_sensor
from .synthetic.build import build_synthetic, synthetic_fingerprint
from .synthetic.simulator import check_randomize, world_builders

log = logging.getLogger(__name__)
SOURCES = ("synthetic", "scans", "recordings", "labelled")


def synthetic_cache_path(cache_dir, preset: str, sim_seed: int, randomize: dict | None,
                         world: str = "embedded") -> Path:
    """Where a simulated world's cache lives: a randomised one beside the default one."""
    tag = ""
    if randomize:
        tag = "-r" + hashlib.sha1(json.dumps(randomize, sort_keys=True).encode()).hexdigest()[:8]
    name = "synthetic" if world == "embedded" else world
    return Path(cache_dir) / f"{name}-{preset}-seed{sim_seed}{tag}"


class _Batches(Dataset):
    """In-memory tensors indexed a whole batch at a time (no per-sample Python)."""

    def __init__(self, x: torch.Tensor, y: torch.Tensor):
        self.x, self.y = x, y

    def __len__(self) -> int:
        return len(self.y)

    def __getitem__(self, idx):
        idx = torch.as_tensor(idx, device=self.x.device)
        return self.x[idx].float(), self.y[idx]


class _ShardedBatches(BatchSampler):
    """Batches of this rank's share (DistributedSampler), reshuffled per epoch."""

    def set_epoch(self, epoch: int) -> None:
        self.sampler.set_epoch(epoch)


def eval_shard(n: int, rank: int, world_size: int) -> range:
    """This rank's scans for validation and test: every scan on exactly one rank. Unlike
    ``DistributedSampler``, no scan is repeated to even out the shards (that would count it
    twice in the test accuracy); metrics are sums reduced across ranks, so shards may differ
    in size."""
    return range(rank, n, world_size)


class MPODataModule(L.LightningDataModule):
    """Fold ``fold`` of the synthetic MPO (``source="synthetic"``) or of scans under ``root``.

    Panoramas are kept in memory as float16 and batches are augmented on the device after
    transfer (random flip + random circular shift, as in the paper), training only.
    """

    def __init__(self, source: str = "synthetic", root: str | None = None, preset: str = "small",
                 sim_seed: int = 0, cache_dir: str = "data/cache", modality: str = "depth",
                 fold: int = 0, batch_size: int = 64, eval_batch_size: int = 256,
                 val_split: str = "set", val_fraction: float = 0.1, split_seed: int = 0,
                 flip: bool = True, shift: bool = True, workers: int = 0,
                 on_bad_scan: str = "raise", category_dirs: dict | None = None,
                 sensor: dict | str | None = None, on_device: bool = True,
                 intensity_scale: float | str = "auto", every_n: int = 1, topic: str | None = None,
                 augment: dict | None = None, randomize: dict | None = None,
                 reflectance: str = "raw", labels: str | None = None, target: str | None = None,
                 target_weight: float = 1.0, world: str = "embedded", mix_synthetic: float = 0.0,
                 rehearse: dict | None = None):
        super().__init__()
        if modality not in MODALITIES:
            raise ConfigError(f"data.modality={modality!r}: choose one of {', '.join(MODALITIES)}")
        if source not in SOURCES:
            raise ConfigError(f"data.source={source!r}: choose one of {', '.join(SOURCES)}")
        if source == "recordings" and not labels:
            raise ConfigError("data.labels is not set: a CSV of recording,start_s,end_s,category[,set]")
        if source == "labelled" and not labels:
            raise ConfigError("data.labels is not set: a CSV of file,category[,sensor][,set]")
        if source == "scans" and not root:
            raise ConfigError("data.root is not set: point it at a Sparse MPO folder")
        if on_bad_scan not in ("raise", "skip"):
            raise ConfigError(f"data.on_bad_scan={on_bad_scan!r}: choose 'raise' or 'skip'")
        if int(every_n) < 1:
            raise ConfigError(f"data.every_n={every_n}: take every n-th rotation, n >= 1")
        check_intensity_scale(intensity_scale)
        self.mix_synthetic, self.rehearse = check_mix(mix_synthetic, source, rehearse)
        self.save_hyperparameters(ignore=["category_dirs"])
        self.category_dirs = dict(category_dirs or {})
        self.sensor = make_sensor(sensor)
        self.reading = {"intensity_scale": intensity_scale, "every_n": int(every_n), "topic": topic}
        self.modality = modality
        self.in_channels = len(CHANNELS[modality])
        self.augment = check_augment(augment)
        self.reflectance = check_reflectance(reflectance)
        if self.reflectance == "rank" and self.augment.get("intensity_gain"):
            raise ConfigError("data.augment.intensity_gain scales raw reflectance: a rank "
                              "(data.reflectance=rank) does not change under a gain")
        self.randomize = check_randomize(randomize)
        if self.randomize and source != "synthetic":
            raise ConfigError("data.randomize varies the simulator: it needs data.source=synthetic")
        world_builders(world)
        if world != "embedded" and source != "synthetic":
            raise ConfigError(f"data.world={world} is a simulated world: it needs data.source=synthetic")
        if float(target_weight) < 0:
            raise ConfigError(f"data.target_weight={target_weight}: a weight >= 0")
        self.target_weight = float(target_weight)
        self.target_x: torch.Tensor | None = None  # data.target's unlabelled scans, at setup
        self._mixed: _Batches | None = None  # real training scans, then data.rehearse's
        self.class_names = list(CATEGORIES)
        self.cache_path: Path | None = None
        self.channels_last = False  # set by the entry point with perf.channels_last

    # -- data on disk
    def _cache_path(self) -> Path:
        h = self.hparams
        if h.source == "synthetic":
            return synthetic_cache_path(h.cache_dir, h.preset, h.sim_seed, self.randomize, self.world)
        labelled = h.source in ("recordings", "labelled")
        source = Path(h.labels if labelled else h.root).resolve()
        key = hashlib.sha1(str(source).encode()).hexdigest()[:8]
        return Path(h.cache_dir) / f"{source.stem if labelled else source.name}-{key}"

    def _rehearsal_path(self) -> Path:
        r = self.rehearse  # the cache its parent's run trained on
        return synthetic_cache_path(self.hparams.cache_dir, r["preset"], r["sim_seed"], r["randomize"])

    def prepare_data(self) -> None:
        h = self.hparams
        if h.source == "synthetic":
            self.cache_path = build_synthetic(self._cache_path(), h.preset, h.sim_seed, self.sensor,
                                              h.workers, self.randomize, self.world)
        elif h.source == "recordings":
            self.cache_path = ingest_spans(Path(h.labels), self._cache_path(), self.sensor,
                                           h.workers, self.reading)
        elif h.source == "labelled":
            self.cache_path = ingest_labelled(Path(h.labels), self._cache_path(), self.sensor,
                                              self.reading)
        elif self._source_gone():
            self.cache_path = self._cache_path()
        else:
            self.cache_path = ingest(Path(h.root), self._cache_path(), self.sensor, h.workers,
                                     h.on_bad_scan, self.category_dirs, self._listing(), self.reading)
        if self.rehearse:
            r = self.rehearse
            build_synthetic(self._rehearsal_path(), r["preset"], r["sim_seed"],
                            make_sensor(r["sensor"]), h.workers, r["randomize"])

    def _source_gone(self) -> bool:
        """data.root is gone but its cache may be here: True when that cache is intact."""
        root = Path(self.hparams.root)
        if root.is_dir():
            return False
        if getattr(self, "_orphan_meta", None) is None:
            self._orphan_meta = cache_without_source(self._cache_path(), root, self.sensor,
                                                     self.reading)
        return True

    def _listing(self) -> list[tuple]:
        """The scan folder's files, listed once (a real dataset has tens of thousands)."""
        if getattr(self, "_entries", None) is None:
            self._entries = list_dataset(Path(self.hparams.root), self.category_dirs)
        return self._entries

    def fingerprint(self) -> str:
        """The content's fingerprint without building anything (the cache records the same)."""
        h = self.hparams
        if h.source == "synthetic":
            return synthetic_fingerprint(h.preset, h.sim_seed, self.sensor, self.randomize, self.world)
        if h.source == "recordings":
            return spans_fingerprint(Path(h.labels), self.sensor, self.reading)
        if h.source == "labelled":
            return labelled_fingerprint(Path(h.labels), self.sensor, self.reading)
        if self._source_gone():
            return self._orphan_meta["fingerprint"]
        return scans_fingerprint(Path(h.root), self._listing(), self.sensor, h.on_bad_scan,
                                 self.reading)

    @property
    def world(self) -> str:
        return self.hparams.get("world", "embedded")  # checkpoints from before worlds: embedded

    def setup(self, stage: str | None = None) -> None:
        if self.world == "heldout" and stage in ("fit", "validate"):
            raise ConfigError("data.world=heldout is never trained or validated on: methods are "
                              "chosen on it (python -m mpo_lightning.heldout ckpt=<model>)")
        if getattr(self, "_split", None) is None:
            self._split = self._load_split()
        if self.hparams.target and self.target_x is None:
            self.target_x = self._load_target()
        device = self._device()  # setup may run before a trainer (and its device) is attached
        if self._split["train"].x.device != device:
            self._split = {k: _Batches(b.x.to(device), b.y.to(device)) for k, b in self._split.items()}
            self._mixed = None
        if self.rehearse and self._mixed is None:
            x, y = self._rehearsal_scans()
            real = self._split["train"]
            self._mixed = _Batches(torch.cat([real.x, x.to(device)]), torch.cat([real.y, y.to(device)]))
        if self.target_x is not None and self.target_x.device != device:
            self.target_x = self.target_x.to(device)

    def _load_target(self) -> torch.Tensor:
        """``data.target``'s scans (files, folders, globs, recordings: every ``every_n``-th
        rotation), read as a checkpoint of this run reads its inputs; no label is read."""
        from .inputs import expand_inputs, read_input, recording_inputs
        from .recordings import is_recording

        hp = {"modality": self.modality, "input_sensor": asdict(self.sensor),
              "input_intensity_scale": self.reading["intensity_scale"],
              "input_reflectance": self.reflectance}
        scans = []
        for f in expand_inputs(self.hparams.target):
            if is_recording(f):
                scans += [x for _, x, _ in recording_inputs(f, hp, self.reading["every_n"],
                                                            self.reading["topic"])]
            else:
                scans.append(read_input(f, hp))
        log.info("data.target: %d unlabelled scans of %s for CORAL (weight %g)", len(scans),
                 self.hparams.target, self.target_weight)
        return torch.stack(scans).to(torch.float16)

    def target_batch(self, n: int) -> torch.Tensor:
        """``n`` of the target scans, drawn with replacement, flipped and shifted as training
        batches are."""
        x = self.target_x
        idx = torch.randint(0, len(x), (n,), device=x.device)
        out = random_flip_shift(x[idx].float(), 0.5 if self.hparams.flip else 0.0, self.hparams.shift)
        return out.contiguous(memory_format=torch.channels_last) if self.channels_last else out

    def tensors(self, split: str) -> tuple[torch.Tensor, torch.Tensor]:
        """The panoramas (float16) and labels of ``train``, ``val`` or ``test``, where they live."""
        return self._split[split].x, self._split[split].y

    def augment_batch(self, x: torch.Tensor, channels: list[int]) -> torch.Tensor:
        """A training batch as training sees it: flipped and shifted, then domain-randomised;
        ``channels``: the panorama channels ``x`` holds (0 depth, 1 reflectance)."""
        x = random_flip_shift(x, 0.5 if self.hparams.flip else 0.0, self.hparams.shift)
        return domain_randomize(x, self.augment, *(channels.index(c) if c in channels else None
                                                     for c in (0, 1)))

    def _rehearsal_scans(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Every scan of ``data.rehearse``'s simulated world, in this run's channels."""
        cache = load_cache(self._rehearsal_path())
        panoramas = cache.panoramas
        if self.reflectance == "rank" and 1 in CHANNELS[self.modality]:
            panoramas = rank_reflectance(panoramas)
        log.info("data.mix_synthetic=%g: %d simulator scans of %s rehearsed", self.mix_synthetic,
                 len(cache.category), cache.path)
        x = torch.from_numpy(np.ascontiguousarray(panoramas[:, CHANNELS[self.modality]]))
        return x, torch.from_numpy(cache.category)

    def _load_split(self) -> dict[str, _Batches]:
        h = self.hparams
        cache = load_cache(self.cache_path or self._cache_path())
        if 1 in CHANNELS[self.modality] and cache.reflectance is not None and not cache.reflectance.all():
            missing = [src for src, ok in zip(cache.source, cache.reflectance) if not ok]
            raise ScanError(f"{missing[0]}: no intensity field, but data.modality={self.modality} "
                            f"needs reflectance ({len(missing)} scans lack it; use data.modality=depth)")
        split = fold_split(cache.category, cache.set, h.fold, h.val_split, h.val_fraction,
                           h.split_seed)
        panoramas = cache.panoramas
        if self.reflectance == "rank" and 1 in CHANNELS[self.modality]:
            panoramas = rank_reflectance(panoramas)  # as model_input does for a real scan
        x = torch.from_numpy(np.ascontiguousarray(panoramas[:, CHANNELS[self.modality]]))
        y = torch.from_numpy(cache.category)
        self.counts = {k: len(v) for k, v in split.items()}
        self.sets = {k: np.asarray(cache.set[v]) for k, v in split.items()}  # cross-fitting groups by set
        self.sources = {k: [cache.source[i] for i in v] for k, v in split.items()}  # what each scan is
        log.info("fold %d (%s): train %d, val %d, test %d scans", h.fold, self.modality,
                 *self.counts.values())
        # a whole fold fits on the device (34,200 scans in float16: 1.7 GB); setup moves it
        return {k: _Batches(x[v], y[v]) for k, v in split.items()}

    def _device(self) -> torch.device:
        if self.hparams.on_device and self.trainer is not None:
            return self.trainer.strategy.root_device
        return torch.device("cpu")

    # -- loaders
    def _loader(self, name: str, train: bool) -> DataLoader:
        ds = self._split[name]
        bs = self.hparams.batch_size if train else self.hparams.eval_batch_size
        if self.trainer is not None and self.trainer.world_size > 1:
            world, rank = self.trainer.world_size, self.trainer.global_rank
            if not train:
                shard = list(eval_shard(len(ds), rank, world))
                return DataLoader(ds, sampler=BatchSampler(shard, bs, drop_last=False), batch_size=None)
            shard = DistributedSampler(ds, world, rank, shuffle=True, seed=self.hparams.split_seed)
            return DataLoader(ds, sampler=_ShardedBatches(shard, bs, drop_last=False), batch_size=None)
        sampler = RandomSampler(ds) if train else SequentialSampler(ds)
        # a last training batch of one scan: batch norm cannot normalise it (fc1's BatchNorm1d
        # raises), so that one scan, a different one each epoch, waits for the next
        lone = train and len(ds) % bs == 1 and len(ds) > 1
        return DataLoader(ds, sampler=BatchSampler(sampler, bs, drop_last=lone), batch_size=None)

    def train_dataloader(self):
        if self._mixed is not None:
            n_real = len(self._split["train"])
            rank = self.trainer.global_rank if self.trainer is not None else 0
            batches = MixedBatches(n_real, len(self._mixed) - n_real, self.hparams.batch_size,
                                   self.mix_synthetic, self.hparams.split_seed * 1000 + rank)
            return DataLoader(self._mixed, sampler=batches, batch_size=None)
        return self._loader("train", True)

    def val_dataloader(self):
        return self._loader("val", False)

    def test_dataloader(self):
        return self._loader("test", False)

    def on_after_batch_transfer(self, batch, dataloader_idx: int):
        x, y = batch
        if self.trainer is not None and self.trainer.training:
            if "sector_mix" in self.augment:  # before the rest: one scene scale for the whole scan
                x, y = sector_mix(x, y, self.augment["sector_mix"], len(CATEGORIES))
            x = self.augment_batch(x, CHANNELS[self.modality])
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return x, y
