"""A model scored on the held-out world (:mod:`mpo_lightning.data.synthetic.heldout`): every
scan of it, simulated as the model's own data was (its sensor, modality and reflectance), the
accuracy, its share per category, the mean probability of the true category, the confusion and
how confident the wrong answers were. Methods are chosen on this, never on the real scans."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from .. import CATEGORIES
from .model import Model, load_model
from .rows import confusion_lines

CONFIDENT = 0.8  # a wrong answer above this probability is a confident one


def heldout_preset(preset: str) -> str:
    """The held-out world's size for a model trained at ``preset``: the same, at most
    ``quick`` (1,200 scans)."""
    return preset if preset in ("tiny", "quick") else "quick"


# the embedded world's scene options: the held-out world's areas are its own
SCENE_OPTIONS = ("open_streets", "variety", "areas_per_set")


def check_sensing(randomize: dict | None) -> dict:
    """``randomize`` for the held-out world: how each of its scans is sensed (``data.randomize``'s
    sensor and intensity options, drawn per scan), never what its areas are."""
    from ..core.errors import ConfigError
    from ..data.synthetic.simulator import check_randomize

    spec = check_randomize(randomize)
    if scene := [k for k in SCENE_OPTIONS if k in spec]:
        raise ConfigError(f"randomize.{scene[0]}: a scene option of the embedded world; the held-out "
                          "world's areas are its own (randomize takes how a scan is sensed)")
    return spec


def heldout_inputs(model: Model | dict, preset: str = "quick", seed: int = 0,
                   cache_dir: str | Path = "data/cache", workers: int = 0, with_names: bool = False,
                   randomize: dict | None = None):
    """Every scan of the held-out world as ``model``'s inputs (float16; ``model``: a
    :class:`Model` or its hyper-parameters) and their categories (and, ``with_names``, what
    each scan is). ``randomize``: each scan sensed with a sensor, mount and roof drawn per scan
    (:func:`check_sensing`; its own cache), where by default it is sensed as the model's data
    was."""
    from ..data.datamodule import MPODataModule

    hp = model.hp if isinstance(model, Model) else model
    dm = MPODataModule(source="synthetic", preset=preset, sim_seed=seed, cache_dir=str(cache_dir),
                       modality=hp.get("modality") or "depth", sensor=hp.get("input_sensor"),
                       reflectance=hp.get("input_reflectance", "raw"), workers=workers,
                       on_device=False, val_split="none", world="heldout",
                       randomize=check_sensing(randomize) or None)
    dm.prepare_data()
    dm.setup("test")
    splits = [s for s in ("train", "val", "test") if len(dm.tensors(s)[1])]
    x = torch.cat([dm.tensors(s)[0] for s in splits])
    y = torch.cat([dm.tensors(s)[1] for s in splits]).numpy()
    return (x, y, [n for s in splits for n in dm.sources[s]]) if with_names else (x, y)


def score_heldout(model: Model | str | Path, preset: str = "quick", seed: int = 0,
                  cache_dir: str | Path = "data/cache", workers: int = 0, batch_size: int = 256,
                  precision: str = "32", randomize: dict | None = None) -> dict:
    """``model`` (a :class:`Model`, a checkpoint or an ONNX file) on every scan of the held-out
    world: ``n``, ``accuracy`` (%), ``per_category`` (%), ``mean_p_true``, ``confusion`` (rows:
    true), ``wrong_confident`` (wrong answers above p 0.8), ``mean_p_wrong``, and ``ece``
    (the expected calibration error over 15 bins of the top probability) beside
    ``mean_confidence``. ``randomize``: the world's scans sensed as :func:`heldout_inputs` says."""
    model = model if isinstance(model, Model) else load_model(model, precision)
    x, y = heldout_inputs(model, preset, seed, cache_dir, workers, randomize=randomize)
    probs = []
    for start in tqdm(range(0, len(x), batch_size), desc="held-out world", unit="batch"):
        probs.append(model.probabilities(x[start:start + batch_size].float()).numpy())
    p = np.concatenate(probs)
    return summarize(p, y, model.classes)


def summarize(p: np.ndarray, y: np.ndarray, names: list[str]) -> dict:
    """The figures of :func:`score_heldout` from probabilities (N, K) and true indices (N,)."""
    pred = p.argmax(1)
    k = len(names)
    confusion = np.zeros((k, k), int)
    np.add.at(confusion, (y, pred), 1)
    right = pred == y
    top = p.max(1)
    return {"n": int(len(y)), "accuracy": round(100.0 * float(right.mean()), 2),
            "per_category": {c: round(100.0 * float(right[y == i].mean()), 1)
                             for i, c in enumerate(names) if (y == i).any()},
            "mean_p_true": round(float(p[np.arange(len(y)), y].mean()), 3),
            "confusion": confusion.tolist(),
            "wrong_confident": int((~right & (top > CONFIDENT)).sum()),
            "mean_p_wrong": round(float(top[~right].mean()), 3) if (~right).any() else None,
            "mean_confidence": round(float(top.mean()), 3),
            "ece": round(calibration_error(top, right), 4)}


def calibration_error(top: np.ndarray, right: np.ndarray, bins: int = 15) -> float:
    """The expected calibration error (Guo et al. 2017): the mean gap between the top
    probability and the accuracy in ``bins`` equal-width bins of it, weighted by their scans."""
    which = np.clip(np.digitize(top, np.linspace(0, 1, bins + 1)[1:-1]), 0, bins - 1)
    counts = np.bincount(which, minlength=bins)
    gap = np.abs(np.bincount(which, top, bins) - np.bincount(which, right.astype(float), bins))
    return float(gap.sum() / max(counts.sum(), 1))


def score_lines(s: dict, names: list[str] = CATEGORIES) -> list[str]:
    """The figures as ``python -m mpo_lightning.heldout`` prints them."""
    return [f"held-out world: {s['n']} scans; accuracy {s['accuracy']:.2f} %; mean p(true) "
            f"{s['mean_p_true']:.3f}; wrong above p {CONFIDENT}: {s['wrong_confident']}"
            + (f" (mean p of the wrong answers {s['mean_p_wrong']:.2f})" if s["mean_p_wrong"] else ""),
            *([f"calibration: mean top probability {s['mean_confidence']:.3f} against accuracy "
               f"{s['accuracy'] / 100:.3f}; expected calibration error {s['ece']:.3f}"]
              if "ece" in s else []),
            "per category: " + ", ".join(f"{c} {v:.1f}" for c, v in s["per_category"].items()),
            *confusion_lines(np.array(s["confusion"]), names)]
