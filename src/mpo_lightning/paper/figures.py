"""The paper's result figures from the runs of the uni-modal table (``reproduce figures``).

Each figure is written as PNG and PDF under ``<outputs>/figures/``, with ``README.md``: the
paper's caption and one sentence, computed from the figure's own data, on what ours shows.
The figures' own work — rotation sweeps at 3.75 deg (96 angles) and Grad-CAM passes over
the test splits — is kept beside each run (``rotation_fine.csv``) and reused.
"""

from __future__ import annotations

import csv
import io
import json
import logging
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from .. import CATEGORIES
from ..core.io import atomic_write_text
from ..viz.figures import grid, plt, save

log = logging.getLogger(__name__)

VARIANTS = ["vgg", "vgg_rwmp", "vgg_hcc", "vgg_hcc_rwmp", "resnet20"]
MODALITIES = ["depth", "reflectance"]
BEST = {"depth": "vgg", "reflectance": "vgg_hcc_rwmp"}  # the paper's best uni-modal models
PAIR = ["vgg", "vgg_hcc_rwmp"]  # the Grad-CAM figures: baseline against the modified VGG
NEEDS_WEIGHTS = {"gradcam_rotation", "gradcam_average", "rotation"}  # the rest: metrics and data
ANGLES = 96  # rotation steps: 3.75 deg, eight per 30 deg ripple of pool5's 12 columns
CAPTIONS = {
    "confusion": "Confusion matrix of best models on a depth and reflectance inputs.",
    "rotation": "Horizontal rotation of an input image vs. accuracy.",
    "gradcam_rotation": "Visualization of contributing features given rotated images, by Grad-CAM.",
    "gradcam_average": "GradCAM of contributing regions which the CNN models activate to predict "
                       "correct categories. Each group shows the average Grad-CAM maps on test sets "
                       "obtained from the baseline VGG (top) and the modified VGG with RWMP and HCC "
                       "(bottom).",
    "examples": "Examples of depth and reflectance images for each place category.",
}


def fold_runs(root: Path, model: str, modality: str) -> dict[int, Path]:
    """The finished runs (with ``metrics.json``) of a model on a modality, by fold."""
    out = {}
    for d in sorted((root / model / modality).glob("fold=*")):
        if (d / "metrics.json").is_file():
            out[int(d.name.split("=")[1])] = d
    return out


class Runs:
    """The runs of one table folder, their best checkpoints and their test splits (loaded
    once per fold and modality)."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._splits: dict = {}
        self._models: dict = {}  # each figure asks again: load a checkpoint once

    def metrics(self, run: Path) -> dict:
        return json.loads((run / "metrics.json").read_text())

    def model(self, run: Path, keep: bool = True):
        """The run's best model; ``keep``: loaded once for the Grad-CAM figures, which come
        back to the same few runs (the rotation sweep reads every run once and keeps none)."""
        from ..models.checkpoints import load_checkpoint_model

        if run in self._models:
            return self._models[run]
        net = load_checkpoint_model(run / "checkpoints" / "best.ckpt")[0].eval()
        if keep:
            self._models[run] = net
        return net

    def test_split(self, run: Path) -> tuple[torch.Tensor, torch.Tensor]:
        from hydra.utils import instantiate
        from omegaconf import OmegaConf

        cfg = OmegaConf.create(self.metrics(run)["config"])
        key = (int(cfg.fold), cfg.data.modality)
        if key not in self._splits:
            dm = instantiate(cfg.data, on_device=False)
            dm.prepare_data()
            dm.setup("test")
            x, y = dm.tensors("test")
            self._splits[key] = (x, y)  # float16 as cached: batches are widened as used
        return self._splits[key]


def rotation_accuracy(net, x: torch.Tensor, y: torch.Tensor, angles: int = ANGLES,
                      batch: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Test accuracy (%) at ``angles`` evenly spaced horizontal rotations, and 360 = 0."""
    width = x.shape[-1]
    shifts = np.rint(np.arange(angles) * width / angles).astype(int)
    correct = np.zeros(angles)
    with torch.inference_mode():
        for i in range(0, len(y), batch):
            xb, yb = x[i:i + batch].float(), y[i:i + batch]
            for a, s in enumerate(shifts.tolist()):
                correct[a] += int((net(torch.roll(xb, s, -1)).argmax(1) == yb).sum())
    acc = 100.0 * correct / max(len(y), 1)
    return np.append(np.arange(angles) * 360.0 / angles, 360.0), np.append(acc, acc[0])


def fine_rotation(runs: Runs, run: Path) -> tuple[np.ndarray, np.ndarray]:
    """The run's rotation sweep at 96 angles, computed once and kept as ``rotation_fine.csv``."""
    path = run / "rotation_fine.csv"
    ckpt = run / "checkpoints" / "best.ckpt"
    if path.is_file() and path.stat().st_mtime >= ckpt.stat().st_mtime:
        rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        if len(rows) == ANGLES + 1:
            return rows[:, 0], rows[:, 1]
    from ..models.inference import prepare_for_inference

    bf16 = str(runs.metrics(run).get("precision", "")).startswith("bf16")  # as the run tested
    # batch norm folded, channels_last, ReLUs behind the pools: the same function, ~3.5 x faster;
    # folded before the bf16 cast, a borderline scan can flip (fold 0 of the v4 quick vgg on
    # depth: 90.8 % at 0 deg against its test's 90.0)
    net = prepare_for_inference(runs.model(run, keep=False))
    x, y = runs.test_split(run)
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        angle, acc = rotation_accuracy(net, x.contiguous(memory_format=torch.channels_last), y)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["angle_deg", "accuracy"])
    w.writerows(zip(angle.round(3).tolist(), acc.round(4).tolist()))
    atomic_write_text(path, buf.getvalue())
    return angle, acc


def confusion_sum(root: Path, model: str, modality: str) -> tuple[np.ndarray, int]:
    """The test confusion matrices of every fold, summed, and the number of folds."""
    runs = fold_runs(root, model, modality)
    mats = [np.array(json.loads((r / "metrics.json").read_text())["confusion"]) for r in runs.values()]
    return (np.sum(mats, axis=0) if mats else np.zeros((len(CATEGORIES),) * 2, int)), len(mats)


def _save_both(fig, out: Path, name: str) -> list[Path]:
    paths = [save(fig, out / f"{name}.png")]
    pdf = out / f"{name}.pdf"
    tmp = pdf.with_name(f".{pdf.stem}.tmp.pdf")
    fig.savefig(tmp)
    tmp.replace(pdf)
    plt.close(fig)
    return paths + [pdf]


def confusion_figure(root: Path, out: Path) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.2))
    notes = []
    for ax, modality in zip(axes, MODALITIES):
        model = BEST[modality]
        counts, n_folds = confusion_sum(root, model, modality)
        rate = counts / np.maximum(counts.sum(1, keepdims=True), 1)
        ax.imshow(rate, cmap="Blues", vmin=0, vmax=1)
        for i in range(len(CATEGORIES)):
            for j in range(len(CATEGORIES)):
                ax.text(j, i, f"{rate[i, j]:.2f}\n({counts[i, j]})", ha="center", va="center",
                        fontsize=7, color="white" if rate[i, j] > 0.6 else "black")
        ax.set_xticks(range(len(CATEGORIES)), CATEGORIES, rotation=35, fontsize=8)
        ax.set_yticks(range(len(CATEGORIES)), CATEGORIES, fontsize=8)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(f"{modality}: {model}, {n_folds} folds, {int(counts.sum())} test scans", fontsize=9)
        off = rate - np.diag(np.diag(rate))
        i, j = np.unravel_index(off.argmax(), off.shape)
        notes.append(f"{modality} ({model}): {100 * np.trace(counts) / max(counts.sum(), 1):.1f} % "
                     f"correct, most confused {CATEGORIES[i]} -> {CATEGORIES[j]} ({rate[i, j]:.2f})")
    fig.tight_layout()
    _save_both(fig, out, "confusion")
    return "; ".join(notes) + "."


POOL5_PERIOD = 30.0  # deg: one column of pool5 (384 columns / 32)


def periodicity(angle, accuracy, period: float = POOL5_PERIOD) -> dict[str, float]:
    """How far the accuracy against rotation repeats every ``period`` (one turn, evenly
    sampled, 360 deg not repeated): its mean over the turn's periods at each phase is the
    periodic part. ``share``: the periodic part's share of the curve's variance (1: it only
    ripples); ``ripple_pp``: the periodic part's peak to peak; ``off_pp``: the largest
    departure from it. With HCC and RWMP a shift by one pool5 column (32 columns, 30 deg)
    moves pool5 around the circle and leaves the row-wise maxima unchanged, so the curve must
    repeat every 30 deg exactly; without HCC the seam moves with the scene, and without RWMP
    fc1 sees where things are."""
    angle, accuracy = np.asarray(angle, float), np.asarray(accuracy, float)
    keep = angle < 360.0
    acc = accuracy[keep]
    periods = int(round(360.0 / period))
    if len(acc) % periods:
        raise ValueError(f"{len(acc)} angles do not divide into {periods} periods of {period:g} deg")
    periodic = np.tile(acc.reshape(periods, -1).mean(0), periods)
    var = float(acc.var())
    return {"share": float(periodic.var()) / var if var > 0 else 1.0,
            "ripple_pp": float(np.ptp(periodic)), "off_pp": float(np.abs(acc - periodic).max())}


def rotation_figure(runs: Runs, out: Path) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    notes, data = [], {}
    todo = [(m, mod, r) for mod in MODALITIES for m in VARIANTS
            for r in fold_runs(runs.root, m, mod).values()]
    curves: dict = {}
    for model, modality, run in tqdm(todo, desc="rotation sweeps (96 angles)", unit="run"):
        curves.setdefault((model, modality), []).append(fine_rotation(runs, run))
    for ax, modality in zip(axes, MODALITIES):
        for model in VARIANTS:
            folds = curves.get((model, modality))
            if not folds:
                continue
            angle = folds[0][0]
            acc = np.stack([a for _, a in folds])
            mean, spread = acc.mean(0), acc.std(0)
            ax.plot(angle, mean, lw=1.2, label=f"{model} ({len(folds)} fold{'s' * (len(folds) > 1)})")
            ax.fill_between(angle, mean - spread, mean + spread, alpha=0.12)
            data[f"{model}/{modality}"] = {"angle": angle.tolist(), "mean": mean.tolist(),
                                           "std": spread.tolist(), "folds": len(folds),
                                           "periodic_30deg": periodicity(angle, mean)}
        ax.set_title(f"{modality} input", fontsize=9)
        ax.set_xlabel("rotation [deg]")
        ax.set_xticks(np.arange(0, 361, 30))
        ax.grid(alpha=0.3)
        if ax.lines:  # a modality with no runs yet has an empty panel
            ax.legend(fontsize=7)
    axes[0].set_ylabel("test accuracy [%], folds' mean and spread")
    fig.tight_layout()
    _save_both(fig, out, "rotation")
    atomic_write_text(out / "rotation.json", json.dumps(data))
    for modality in MODALITIES:
        drops = {m: (d["mean"][0] - min(d["mean"])) for m in VARIANTS
                 if (d := data.get(f"{m}/{modality}"))}
        if drops:
            notes.append(f"{modality}: the largest drop below 0 deg is "
                         + ", ".join(f"{m} {v:.1f} pp" for m, v in drops.items()))
    for modality in MODALITIES:
        found = {m: d["periodic_30deg"] for m in VARIANTS if (d := data.get(f"{m}/{modality}"))}
        if found:
            notes.append(f"{modality}: the share of the curve that repeats every 30 deg is "
                         + ", ".join(f"{m} {f['share']:.2f} (ripple {f['ripple_pp']:.1f} pp, "
                                     f"off it by up to {f['off_pp']:.1f})" for m, f in found.items()))
    notes.append("at 0 deg a curve can differ from the table by a scan or so: the sweep runs "
                 "with batch norm folded into the weights before the bf16 cast")
    return "; ".join(notes) + "."


def _first_of(y: torch.Tensor, category: str) -> int | None:
    idx = torch.nonzero(y == CATEGORIES.index(category)).flatten()
    return int(idx[len(idx) // 2]) if len(idx) else None


def gradcam_rotation_figure(runs: Runs, out: Path, fold: int = 0) -> str:
    from ..viz.gradcam import gradcam

    rows, shown = [], 0
    for category in ("coast", "residential"):
        for modality in MODALITIES:
            for model in PAIR:
                run = fold_runs(runs.root, model, modality).get(fold)
                if run is None:
                    continue
                x, y = runs.test_split(run)
                i = _first_of(y, category)
                if i is None:
                    continue
                net = runs.model(run)
                w = x.shape[-1]
                scan = x[i].float()
                rolled = torch.stack([torch.roll(scan, s, -1) for s in (0, w // 4, w // 2, 3 * w // 4)])
                with torch.inference_mode():
                    pred = net(rolled).argmax(1)
                maps = gradcam(net, rolled, pred)[""]
                rows.append([(rolled[r, 0].numpy(), (m / (m.max() + 1e-8)).numpy(),
                              f"{category} {modality}, {model} -> {CATEGORIES[int(pred[r])]}")
                             for r, m in enumerate(maps)])
                shown += int((pred == int(y[i])).sum())
    fig = grid(rows, col_titles=["0 deg", "90 deg", "180 deg", "270 deg"],
               suptitle=f"Grad-CAM of rotated test scans (fold {fold})")
    _save_both(fig, out, "gradcam_rotation")
    return f"{shown} of {4 * len(rows)} rotated scans classified correctly."


def gradcam_average_figure(runs: Runs, out: Path) -> str:
    from ..viz.gradcam import class_averages, class_maps

    notes = []
    for modality in MODALITIES:
        rows, summaries = [], {}
        averages = {}
        for model in PAIR:
            total = None
            for run in fold_runs(runs.root, model, modality).values():
                x, y = runs.test_split(run)
                batches = [(x[i:i + 256].float(), y[i:i + 256]) for i in range(0, len(y), 256)]
                maps = class_maps(runs.model(run), batches, len(CATEGORIES))
                total = maps if total is None else _add(total, maps)
            if total is not None:
                averages[model] = class_averages(total, CATEGORIES)
        if not averages:
            continue
        for c, name in enumerate(CATEGORIES):
            for model, (relu, signed, summary) in averages.items():
                entry = summary[name]
                zero = entry["correct"] and entry["relu_max"][""] <= 1e-3
                blank = np.zeros_like(relu[""][c])
                rows.append([(blank, relu[""][c], f"{name}, {model}: {entry['correct']} correct"
                              + (" — zero: evidence negative everywhere" if zero else "")),
                             (blank, signed[""][c], f"{name}, {model}: signed", True)])
                summaries[f"{model}/{name}"] = entry
        fig = grid(rows, col_titles=["Grad-CAM (ReLU, as the paper)", "signed"],
                   suptitle=f"Grad-CAM averaged over the correct test scans of every fold: {modality}")
        _save_both(fig, out, f"gradcam_average_{modality}")
        atomic_write_text(out / f"gradcam_average_{modality}.json", json.dumps(summaries, indent=1))
        zeros = [k for k, e in summaries.items() if e["correct"] and e["relu_max"][""] <= 1e-3]
        notes.append(f"{modality}: " + (f"zero ReLU'd averages for {', '.join(zeros)} (their "
                                        "signed maps are negative everywhere)" if zeros else
                                        "every category's average is non-zero"))
    return "; ".join(notes) + "."


def _add(a: dict, b: dict) -> dict:
    return {"relu": {s: a["relu"][s] + b["relu"][s] for s in a["relu"]},
            "signed": {s: a["signed"][s] + b["signed"][s] for s in a["signed"]},
            "zero_scores": a["zero_scores"] + b["zero_scores"], "counts": a["counts"] + b["counts"],
            "examples": a["examples"]}


def examples_figure(runs: Runs, out: Path) -> str:
    """Two scans per category from two different sets (the test sets of two folds), each
    from the middle of its set's scans, depth above reflectance."""
    folds = sorted(fold_runs(runs.root, "vgg", "depth"))
    picks = folds[:1] + folds[len(folds) // 2:][:1] if len(folds) > 1 else folds
    rows = []
    for name in CATEGORIES:
        row = []
        for fold in picks:
            x, y = runs.test_split(fold_runs(runs.root, "vgg", "depth")[fold])
            refl = fold_runs(runs.root, "vgg", "reflectance").get(fold)
            xr = runs.test_split(refl)[0] if refl else None
            i = _first_of(y, name)
            if i is None:
                continue
            row.append((x[i, 0].float().numpy(), None, f"{name}, depth (set {fold}, scan {i})"))
            if xr is not None:
                row.append((xr[i, 0].float().numpy(), None, f"{name}, reflectance (set {fold})"))
        rows.append(row)
    fig = grid(rows, suptitle="Examples from two different sets of each category")
    _save_both(fig, out, "examples")
    return f"scans from the test sets of folds {' and '.join(map(str, picks))} (different sets)."


def make(root: Path, out: Path) -> Path:
    """Every figure from the runs under ``root`` (``<outputs>/<table folder>``) into ``out``:
    the rotation sweep (most of the work: 96 angles of every run) last, and ``README.md``
    rewritten after each figure, so that an interrupted run leaves the figures it drew."""
    out.mkdir(parents=True, exist_ok=True)
    runs = Runs(root)
    steps = {"confusion": lambda: confusion_figure(root, out),
             "gradcam_rotation": lambda: gradcam_rotation_figure(runs, out),
             "gradcam_average": lambda: gradcam_average_figure(runs, out),
             "examples": lambda: examples_figure(runs, out),
             "rotation": lambda: rotation_figure(runs, out)}
    files = {"confusion": ["confusion"], "rotation": ["rotation"],
             "gradcam_rotation": ["gradcam_rotation"],
             "gradcam_average": [f"gradcam_average_{m}" for m in MODALITIES], "examples": ["examples"]}
    # a results ledger keeps each run's metrics.json and no checkpoints: what needs the
    # weights is listed as not drawn, and the rest is drawn
    weights = next(root.rglob("best.ckpt"), None) is not None
    notes: dict[str, str] = {}
    drawn: set[str] = set()
    for key, draw in steps.items():
        if key in NEEDS_WEIGHTS and not weights:
            notes[key] = (f"not drawn: it needs the runs' checkpoints, and `{root}` holds none "
                          "(a results ledger keeps only each run's metrics.json).")
            log.warning("figure %s not drawn: no checkpoints under %s", key, root)
        else:
            notes[key] = draw()
            drawn.add(key)
        lines = [f"# The paper's result figures, from the runs under `{root}`", ""]
        for name, caption in CAPTIONS.items():
            lines += [f"## {name}", "", f"Paper: *{caption}*", ""]
            if name not in notes:
                lines += ["Ours: not drawn yet.", ""]
                continue
            lines += [f"Ours: {notes[name]}", ""]
            if name in drawn:
                lines += [f"![{f}]({f}.png) ([PDF]({f}.pdf))" for f in files[name]] + [""]
        atomic_write_text(out / "README.md", "\n".join(lines))
        if key in drawn:
            log.info("figure %s written to %s", key, out)
    return out
