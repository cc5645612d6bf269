"""Hand-engineered baselines of the paper's uni-modal table, each an RBF-SVM whose C and gamma
come from a grid search: LBP and GIST on a panorama, and a Spin-Image of the point cloud in
scanner-centred cylindrical coordinates (depth only).

``python -m mpo_lightning.baselines [--outputs DIR] [--experiment NAME] [--preset P] [--folds 0..9]``
writes ``metrics.json`` per (approach, modality, fold), in the layout the report reads."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from . import CATEGORIES
from .data.cache import build_synthetic, load_cache
from .data.folds import fold_split
from .data.projection import HDL32E
from .utils import atomic_write_json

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


_GABOR = None


def _gabor_bank(shape=(32, 384)):
    """Frequency responses of a 3-scale x 8-orientation Gabor bank (scikit-image kernels)."""
    global _GABOR
    if _GABOR is None:
        from skimage.filters import gabor_kernel

        bank = []
        for freq in (0.25, 0.125, 0.0625):
            for k in range(8):
                kern = np.real(gabor_kernel(freq, theta=np.pi * k / 8))
                pad = np.zeros(shape)
                kh, kw = min(kern.shape[0], shape[0]), min(kern.shape[1], shape[1])
                pad[:kh, :kw] = kern[:kh, :kw]
                bank.append(np.fft.rfft2(np.roll(pad, (-(kh // 2), -(kw // 2)), (0, 1))))
        _GABOR = np.stack(bank)
    return _GABOR


def gist_features(images: np.ndarray) -> np.ndarray:
    """GIST: mean Gabor energy per filter on a 4 x 4 grid, all images at once (FFT)."""
    bank = _gabor_bank(images.shape[-2:])
    spec = np.fft.rfft2(images)[:, None] * bank[None]  # circular along the azimuth, as fits
    energy = np.abs(np.fft.irfft2(spec, s=images.shape[-2:]))
    n, f, h, w = energy.shape
    cells = energy.reshape(n, f, GIST_GRID, h // GIST_GRID, GIST_GRID, w // GIST_GRID).mean((3, 5))
    return cells.reshape(n, -1).astype(np.float32)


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


APPROACHES = {
    "lbp_rbf_svm": (lbp_features, ("depth", "reflectance")),
    "gist_rbf_svm": (gist_features, ("depth", "reflectance")),
    "spin_image_rbf_svm": (spin_image_features, ("depth",)),
}
GRID = {"svc__C": [1.0, 10.0, 100.0], "svc__gamma": ["scale", 0.01, 0.1]}


def fit_and_test(features: np.ndarray, labels: np.ndarray, split: dict, seed: int = 0):
    from sklearn.model_selection import GridSearchCV, StratifiedKFold
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    train = np.concatenate([split["train"], split["val"]])
    search = GridSearchCV(make_pipeline(StandardScaler(), SVC(kernel="rbf")), GRID,
                          cv=StratifiedKFold(3, shuffle=True, random_state=seed), n_jobs=1)
    search.fit(features[train], labels[train])
    pred = search.predict(features[split["test"]])
    return pred, search.best_params_


def run(outputs: Path, experiment: str, preset: str, folds: list[int], cache_dir: Path,
        seed: int = 0, cache_path: Path | None = None) -> list[Path]:
    """``cache_path``: an existing cache (e.g. ingested real scans); else the synthetic MPO."""
    if cache_path is None:
        cache_path = build_synthetic(cache_dir / f"synthetic-{preset}-seed{seed}", preset, seed)
    cache = load_cache(cache_path)
    pano = cache.panoramas.astype(np.float32)
    written = []
    for approach, (extract, modalities) in APPROACHES.items():
        for modality in modalities:
            start = time.time()
            feats = extract(pano[:, 0 if modality == "depth" else 1])
            for k in folds:
                split = fold_split(cache.category, cache.set, k, seed=seed)
                pred, best = fit_and_test(feats, cache.category, split, seed)
                y = cache.category[split["test"]]
                per = {c: float((pred[y == i] == i).mean() * 100) if (y == i).any() else 0.0
                       for i, c in enumerate(CATEGORIES)}
                path = outputs / experiment / approach / modality / f"fold={k}" / "metrics.json"
                atomic_write_json(path, {
                    "model": approach, "modality": modality, "fold": k,
                    "total": float((pred == y).mean() * 100), "per_category": per,
                    "n_test": int(len(y)), "best_params": best, "preset": preset,
                    "wall_s": round(time.time() - start, 2)})
                written.append(path)
                print(f"{approach:20s} {modality:12s} fold {k}: {(pred == y).mean() * 100:6.2f} %  {best}")
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.baselines", description=__doc__)
    ap.add_argument("--outputs", type=Path, default=Path("outputs"))
    ap.add_argument("--experiment", default="unimodal")
    ap.add_argument("--preset", default="small")
    ap.add_argument("--folds", default="0..9")
    ap.add_argument("--cache-dir", type=Path, default=Path("data/cache"))
    args = ap.parse_args(argv)
    a, _, b = args.folds.partition("..")
    folds = list(range(int(a), int(b or a) + 1))
    run(args.outputs, args.experiment, args.preset, folds, args.cache_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
