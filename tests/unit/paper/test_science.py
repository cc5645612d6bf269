"""Properties that the paper's numbers rest on: the panoramas and labels line up, folds are the
scanning sets, evaluation sees the data as it is, and the pipeline learns."""

import hashlib

import lightning as L
import numpy as np
import pytest
import torch
from torch import nn

from mpo_lightning import CATEGORIES
from mpo_lightning.data import load_cache
from mpo_lightning.data.datamodule import MPODataModule, eval_shard


def tiny(cache_dir, **kw) -> MPODataModule:
    dm = MPODataModule(preset="tiny", cache_dir=str(cache_dir), **kw)
    dm.prepare_data()
    dm.setup()
    return dm


def batches(loader) -> tuple[torch.Tensor, torch.Tensor]:
    xs, ys = zip(*loader)
    return torch.cat(xs), torch.cat(ys)


def digest(image: torch.Tensor | np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(np.asarray(image, np.float16)).tobytes()).hexdigest()


@pytest.mark.parametrize("fold", [0, 3, 9])
def test_test_split_is_set_k_of_every_category_with_its_own_labels(cache_dir, fold):
    dm = tiny(cache_dir, modality="both", fold=fold)
    cache = load_cache(dm.cache_path)
    rows = np.flatnonzero(cache.set == fold)  # the cache's index, in its order
    assert sorted(set(cache.category[rows])) == list(range(len(CATEGORIES)))
    x, y = batches(dm.test_dataloader())
    np.testing.assert_array_equal(y.numpy(), cache.category[rows])  # row by row
    np.testing.assert_array_equal(x.numpy(), cache.panoramas[rows].astype(np.float32))


def test_every_training_and_validation_scan_keeps_its_label(cache_dir):
    dm = tiny(cache_dir, modality="depth", fold=4)
    cache = load_cache(dm.cache_path)
    label = {digest(p): (int(c), int(s)) for p, c, s in
             zip(cache.panoramas[:, :1], cache.category, cache.set)}
    assert len(label) == len(cache.source)  # every tiny panorama is distinct
    for name, loader in (("train", dm.train_dataloader()), ("val", dm.val_dataloader())):
        x, y = batches(loader)
        found = [label[digest(img)] for img in x.numpy()]
        assert [c for c, _ in found] == y.tolist(), name
        assert 4 not in {s for _, s in found}, f"{name} holds the test set"
    assert {s for _, s in (label[digest(i)] for i in batches(dm.val_dataloader())[0].numpy())} == {5}


class _Probe(L.LightningModule):
    """Records the batches each loop hands to the model."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(1))
        self.seen = {"train": [], "val": [], "test": []}

    def _see(self, stage, batch):
        self.seen[stage].append(batch[0].detach().cpu())
        return (self.w * batch[0].mean()).sum()

    def training_step(self, batch, i):
        return self._see("train", batch)

    def validation_step(self, batch, i):
        self._see("val", batch)

    def test_step(self, batch, i):
        self._see("test", batch)

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def test_val_and_test_batches_are_never_augmented_and_train_batches_are(cache_dir):
    dm = tiny(cache_dir, modality="both", fold=1, batch_size=16)
    plain = {name: batches(getattr(dm, f"{name}_dataloader")())[0]
             for name in ("train", "val", "test")}  # no trainer attached: no augmentation
    probe = _Probe()
    trainer = L.Trainer(max_epochs=1, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=0)
    trainer.fit(probe, datamodule=dm)
    trainer.test(probe, datamodule=dm, verbose=False)
    torch.testing.assert_close(torch.cat(probe.seen["val"]), plain["val"], rtol=0, atol=0)
    torch.testing.assert_close(torch.cat(probe.seen["test"]), plain["test"], rtol=0, atol=0)
    # training batches are flipped and shifted: hardly any image arrives as stored
    stored = {digest(img) for img in plain["train"].numpy()}
    trained = torch.cat(probe.seen["train"])
    assert len(trained) == len(plain["train"])
    assert sum(digest(img) in stored for img in trained.numpy()) < 0.1 * len(trained)


@pytest.mark.parametrize("n,world", [(24, 2), (25, 2), (23, 3), (5, 8)])
def test_eval_shards_count_every_scan_exactly_once(n, world):
    shards = [list(eval_shard(n, r, world)) for r in range(world)]
    assert sorted(sum(shards, [])) == list(range(n))


def test_setup_places_the_fold_on_the_trainers_device(cache_dir, monkeypatch):
    dm = tiny(cache_dir)  # set up before any trainer: host memory
    assert dm.tensors("train")[0].device.type == "cpu"
    monkeypatch.setattr(dm, "_device", lambda: torch.device("meta"))  # a trainer on a device
    dm.setup("fit")
    for split in ("train", "val", "test"):
        assert {t.device.type for t in dm.tensors(split)} == {"meta"}


def test_flat_layout_ranks_sets_within_each_category(tmp_path):
    """A release that numbers sets across categories (class c: sets 10c+1, 10c+2, 10c+3) still
    tests set k of every category in fold k."""
    from mpo_lightning.data import fold_split, ingest
    from mpo_lightning.data.synthetic.simulator import simulate_scan

    for c in range(6):
        for s in range(3):
            pts = simulate_scan(CATEGORIES[c], s, 0)[:2048]
            grid = np.zeros((32, 64, 4), np.float32)
            grid.reshape(-1, 4)[: len(pts)] = pts
            np.save(tmp_path / f"class{c}_set{10 * c + s + 1:03d}_scan00000.npy", grid)
    cache = load_cache(ingest(tmp_path, tmp_path / "cache", workers=1))
    for k in range(3):
        test = fold_split(cache.category, cache.set, k)["test"]
        assert sorted(cache.category[test]) == list(range(6)), f"fold {k}"
        assert all(f"_set{10 * c + k + 1:03d}_" in cache.source[i]
                   for i, c in zip(test, cache.category[test]))


def test_set_validation_needs_three_sets():
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.data import fold_split

    cat, sets = np.repeat(np.arange(6), 4), np.tile([0, 0, 1, 1], 6)
    with pytest.raises(ConfigError, match="val_split=set needs at least 3 sets.*val_split=random"):
        fold_split(cat, sets, 0)
    assert len(fold_split(cat, sets, 0, val="random")["train"]) > 0


@pytest.mark.e2e
@pytest.mark.parametrize("modality,fold", [("depth", 0), ("reflectance", 3)])
def test_a_tiny_run_learns_well_above_chance(cache_dir, tmp_path, modality, fold):
    """Ten short epochs of what the entry point runs (``train``, in this process): a broken
    pairing of panoramas and labels, a dead gradient or a test on the wrong scans all end near
    chance (16.7 %, 4 of 24). Half right (12 of 24, three times chance) is the bar: a broken
    pipeline reaches it with a probability of ~2e-4. Filters x 0.25, not the tiny profile's
    0.125: at 0.125 precision and CPU moved a healthy run across the bar (depth fold 0 9 of
    24 in bf16 on an AVX-512-bf16 EPYC, 13 in fp32; reflectance fold 3 13-14 in fp32); at 0.25
    these and depth fold 5 gave 16-22 of 24 in both precisions there."""
    import json

    from mpo_lightning.train import train
    from tests.helpers import NO_TEST_FIGURES, tiny_config

    train(tiny_config(f"data.modality={modality}", f"fold={fold}", "trainer.max_epochs=10",
                      "model_width=0.25", "optim.lr=1e-2", "data.batch_size=16", *NO_TEST_FIGURES,
                      cache_dir=cache_dir, output_root=tmp_path))
    m = json.loads((tmp_path / "default" / "vgg" / modality / f"fold={fold}" / "metrics.json").read_text())
    assert m["n_test"] == 24 and m["total"] >= 50, m["total"]
    assert sum(m["confusion"][i][i] for i in range(6)) >= 12


# ------------------------------------------------------------------ the SVM baselines


def test_svm_never_trains_on_the_test_scans():
    """Noise features with random labels: an SVM that has seen the test scans recalls their
    labels (100 % here); one that has not scores about chance."""
    from mpo_lightning.data import fold_split
    from mpo_lightning.paper.baselines import fit_and_test, svm_training_rows

    rng = np.random.default_rng(0)
    cat, sets = np.repeat(np.arange(6), 40), np.tile(np.repeat(np.arange(10), 4), 6)
    labels = rng.integers(0, 6, len(cat))
    feats = rng.normal(size=(len(cat), 64)).astype(np.float32)
    memorise = {"svc__C": [1000.0], "svc__gamma": ["scale"]}
    for k in range(10):
        split = fold_split(cat, sets, k)
        assert not set(svm_training_rows(split)) & set(split["test"])
    for k in (0, 1, 2):
        split = fold_split(cat, sets, k)
        pred, _ = fit_and_test(feats, labels, sets, split, grid=memorise)
        assert (pred == labels[split["test"]]).mean() < 0.5


def test_grid_search_holds_out_whole_sets():
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.paper.baselines import inner_folds

    sets = np.tile(np.repeat(np.arange(9), 4), 6)
    folds = inner_folds(sets)
    assert len(folds) == 3
    for train, held in folds:
        assert not set(sets[train]) & set(sets[held])
    np.testing.assert_array_equal(np.sort(np.concatenate([h for _, h in folds])), np.arange(len(sets)))
    with pytest.raises(ConfigError, match="at least 2 training sets"):
        inner_folds(np.zeros(10, int))


def _gist_reference(images: np.ndarray) -> np.ndarray:
    """GIST by a linear convolution (SciPy) of explicitly padded images: columns wrapped (the
    azimuth is circular), rows zero-padded, every kernel centred and whole."""
    from scipy.signal import fftconvolve
    from skimage.filters import gabor_kernel

    from mpo_lightning.paper.baselines import GIST_GRID

    n, h, w = images.shape
    out = []
    for freq in (0.25, 0.125, 0.0625):
        for k in range(8):
            kern = np.real(gabor_kernel(freq, theta=np.pi * k / 8))
            ph, pw = kern.shape[0] // 2, kern.shape[1] // 2
            padded = np.pad(np.pad(images, ((0, 0), (0, 0), (pw, pw)), mode="wrap"),
                            ((0, 0), (ph, ph), (0, 0)))
            energy = np.abs(fftconvolve(padded, kern[None], mode="valid", axes=(1, 2)))
            out.append(energy.reshape(n, GIST_GRID, h // GIST_GRID, GIST_GRID, w // GIST_GRID).mean((2, 4)))
    return np.stack(out, 1).reshape(n, -1)


def test_gist_is_a_centred_convolution_that_does_not_wrap_rows():
    from mpo_lightning.paper.baselines import gist_features

    rng = np.random.default_rng(1)
    images = rng.random((3, 32, 384)).astype(np.float32)
    images[:, 20:] = 0  # the lower rows empty: a kernel that wraps bottom to top would show
    images[:, :4] *= 4
    np.testing.assert_allclose(gist_features(images), _gist_reference(images), rtol=2e-3, atol=2e-4)


def test_gist_in_chunks_equals_gist_at_once():
    from mpo_lightning.paper.baselines import gist_features

    images = np.random.default_rng(2).random((7, 32, 384)).astype(np.float32)
    np.testing.assert_allclose(gist_features(images, chunk=3), gist_features(images, chunk=64),
                               rtol=1e-5, atol=1e-6)
