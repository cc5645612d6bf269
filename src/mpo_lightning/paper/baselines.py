"""Hand-engineered baselines of the paper's uni-modal table, each an RBF-SVM whose C and gamma
come from a grid search: LBP and GIST on a panorama, and a Spin-Image of the point cloud in
scanner-centred cylindrical coordinates (depth only).

:func:`run` writes ``metrics.json`` per (approach, modality, fold), in the layout the report
reads; the command is ``python -m mpo_lightning.baselines``."""

from __future__ import annotations

import time
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import CATEGORIES
from ..core.errors import ConfigError
from ..core.io import atomic_write_json
from ..data.cache import load_cache
from ..data.folds import fold_split
from ..data.projection import HDL32E

LBP_P, LBP_R = 8, 1
GIST_GRID = 4


def lbp_features(images: np.ndarray) -> np.ndarray:
    """Uniform LBP histograms (P=8, R=1) on a 1 x 4 grid of azimuth sectors (scikit-image)."""
    from skimage.feature import local_binary_pattern

    n_bins = LBP_P + 2
    out = []
    for img in images:  # scikit-image takes one image at a time
        codes = local_binary_pattern((img * 255).astype(np.uint8), LBP_P, LBP_R, "uniform")
        hist = [np.bincount(s.ravel().astype(int), minlength=n_bins)[:n_bins] / s.size
                for s in np.array_split(codes, 4, axis=1)]
        out.append(np.concatenate(hist))
    return np.asarray(out, np.float32)


GIST_CHUNK = 64  # images per FFT batch: GIST's memory is independent of the dataset's size


@lru_cache(maxsize=4)
def _gabor_bank(shape: tuple[int, int]) -> tuple[np.ndarray, int]:
    """Frequency responses of a 3-scale x 8-orientation Gabor bank (scikit-image kernels), each
    centred on the origin, over images whose rows are zero-padded by the returned amount: the
    largest kernel (51 px) is taller than a panorama (32 rows), so without the padding the FFT
    would wrap it from the bottom row to the top. Along the azimuth the panorama is circular,
    and so is the convolution."""
    from skimage.filters import gabor_kernel

    kernels = [np.real(gabor_kernel(freq, theta=np.pi * k / 8))
               for freq in (0.25, 0.125, 0.0625) for k in range(8)]
    pad_rows = max(k.shape[0] for k in kernels) // 2
    h, w = shape[0] + 2 * pad_rows, shape[1]
    bank = []
    for kern in kernels:
        kh, kw = kern.shape
        full = np.zeros((h, w), np.float32)
        full[:kh, :kw] = kern
        bank.append(np.fft.rfft2(np.roll(full, (-(kh // 2), -(kw // 2)), (0, 1))))
    return np.stack(bank).astype(np.complex64), pad_rows


def gist_features(images: np.ndarray, chunk: int = GIST_CHUNK) -> np.ndarray:
    """GIST: mean Gabor energy per filter on a 4 x 4 grid, ``chunk`` images and one filter at
    a time (FFT convolution; peak memory ~60 MB whatever the number of images: the bench
    measures it)."""
    h, w = images.shape[-2:]
    bank, pad = _gabor_bank((h, w))
    out = np.empty((len(images), len(bank), GIST_GRID, GIST_GRID), np.float32)
    for i in range(0, len(images), chunk):
        block = np.pad(np.asarray(images[i:i + chunk], np.float32), ((0, 0), (pad, pad), (0, 0)))
        spec = np.fft.rfft2(block)
        for f, response in enumerate(bank):
            energy = np.abs(np.fft.irfft2(spec * response, s=block.shape[-2:]))[:, pad:pad + h]
            out[i:i + chunk, f] = energy.reshape(-1, GIST_GRID, h // GIST_GRID, GIST_GRID,
                                                 w // GIST_GRID).mean((2, 4))
        del block, spec, energy  # not alive beside the next chunk's
    return out.reshape(len(images), -1)


def spin_image_features(depth: np.ndarray, bins: int = 16, max_rho: float = 50.0) -> np.ndarray:
    """One spin image per scan: points back-projected from the depth panorama (the real
    reader's geometry), histogrammed over (radial distance, height) about the scanner axis."""
    h, w = depth.shape[-2:]
    pitch = np.radians(np.linspace(HDL32E.fov_up, HDL32E.fov_down, h))[:, None]
    r = depth * HDL32E.max_range
    rho = r * np.cos(pitch)
    z = r * np.sin(pitch)
    valid = r > 0
    edges_r = np.linspace(0, max_rho, bins + 1)
    edges_z = np.linspace(-3, 12, bins + 1)
    ir = np.clip(np.digitize(rho, edges_r) - 1, 0, bins - 1)
    iz = np.clip(np.digitize(z, edges_z) - 1, 0, bins - 1)
    flat = (np.arange(len(depth))[:, None, None] * bins * bins + ir * bins + iz)[valid]
    hist = np.bincount(flat, minlength=len(depth) * bins * bins).reshape(len(depth), -1)
    return (hist / np.maximum(hist.sum(1, keepdims=True), 1)).astype(np.float32)


def features_in_chunks(extract, images: np.ndarray, chunk: int = 512) -> np.ndarray:
    """``extract`` over float32 chunks of a (memory-mapped) float16 stack: a real 34,200-scan
    cache is never held in memory as float32 at once."""
    return np.concatenate([extract(np.asarray(images[i:i + chunk], np.float32))
                           for i in range(0, len(images), chunk)])


APPROACHES = {
    "lbp_rbf_svm": (lbp_features, ("depth", "reflectance")),
    "gist_rbf_svm": (gist_features, ("depth", "reflectance")),
    "spin_image_rbf_svm": (spin_image_features, ("depth",)),
}
GRID = {"svc__C": [1.0, 10.0, 100.0], "svc__gamma": ["scale", 0.01, 0.1]}


def svm_training_rows(split: dict) -> np.ndarray:
    """The SVM trains on the fold's training and validation scans (its grid search is its own
    validation), never on the test set."""
    return np.concatenate([split["train"], split["val"]])


def inner_folds(sets: np.ndarray, n_splits: int = 3) -> list[tuple[np.ndarray, np.ndarray]]:
    """The grid search's own folds over the training scans, holding out whole sets: a set's
    scans are neighbouring 2 Hz frames of one drive, and shuffling them across the folds would
    reward the C and gamma that memorise a drive."""
    from sklearn.model_selection import GroupKFold

    n_groups = len(np.unique(sets))
    if n_groups < 2:
        raise ConfigError(f"the SVM's grid search holds out whole sets and needs at least 2 "
                          f"training sets; this fold has {n_groups}")
    return list(GroupKFold(min(n_splits, n_groups)).split(sets, groups=sets))


def fit_and_test(features: np.ndarray, labels: np.ndarray, sets: np.ndarray, split: dict,
                 grid: dict = GRID):
    """A grid-searched RBF-SVM (C, gamma by set-held-out CV) trained on the fold's training
    scans; its predictions on the fold's test scans and the parameters chosen."""
    from sklearn.model_selection import GridSearchCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    train = svm_training_rows(split)
    search = GridSearchCV(make_pipeline(StandardScaler(), SVC(kernel="rbf")), grid,
                          cv=inner_folds(sets[train]), n_jobs=1)
    search.fit(features[train], labels[train])
    pred = search.predict(features[split["test"]])
    return pred, search.best_params_


def run(outputs: Path, experiment: str, folds: list[int], cache_path: Path) -> list[Path]:
    """Every approach on every fold of the cache at ``cache_path`` (the one the CNN runs of the
    same data use: :func:`mpo_lightning.runs.config.datamodule` builds it)."""
    cache = load_cache(cache_path, mmap=True)
    written = []
    for approach, (extract, modalities) in APPROACHES.items():
        for modality in modalities:
            start = time.time()
            feats = features_in_chunks(extract, cache.panoramas[:, 0 if modality == "depth" else 1])
            for k in folds:
                split = fold_split(cache.category, cache.set, k)
                pred, best = fit_and_test(feats, cache.category, cache.set, split)
                y = cache.category[split["test"]]
                per = {c: float((pred[y == i] == i).mean() * 100) if (y == i).any() else 0.0
                       for i, c in enumerate(CATEGORIES)}
                path = outputs / experiment / approach / modality / f"fold={k}" / "metrics.json"
                atomic_write_json(path, {
                    "model": approach, "modality": modality, "fold": k,
                    "total": float((pred == y).mean() * 100), "per_category": per,
                    "n_test": int(len(y)), "best_params": best, "cache": str(cache_path),
                    "wall_s": round(time.time() - start, 2)})
                written.append(path)
                print(f"{approach:20s} {modality:12s} fold {k}: {(pred == y).mean() * 100:6.2f} %  {best}")
    return written
