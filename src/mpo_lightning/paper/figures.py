"""The paper's result figures from the runs of the uni-modal table (``reproduce figures``).

Each figure is written as PNG and PDF under ``<outputs>/figures/``, with ``README.md``: the
paper's caption and one sentence, computed from the figure's own data, on what ours shows,
and each figure's numbers as JSON beside it. Every figure comes from what the runs wrote when
they were tested — ``metrics.json`` (confusion, the 96-angle rotation curve) and
``gradcam.json`` (the Grad-CAM sums and the rotated examples' maps) — and the data (the
panoramas the examples show): no checkpoint is read, so a results ledger draws them all. A run
that lacks a figure's data is named, with what it is needed for.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import torch

from .. import CATEGORIES
from ..callbacks.rotation import periodicity  # noqa: F401  (re-exported: the figures' measure)
from ..core.errors import ConfigError
from ..core.io import atomic_write_text
from ..viz.figures import grid, plt, save

log = logging.getLogger(__name__)

VARIANTS = ["vgg", "vgg_rwmp", "vgg_hcc", "vgg_hcc_rwmp", "resnet20"]
MODALITIES = ["depth", "reflectance"]
BEST = {"depth": "vgg", "reflectance": "vgg_hcc_rwmp"}  # the paper's best uni-modal models
PAIR = ["vgg", "vgg_hcc_rwmp"]  # the Grad-CAM figures: baseline against the modified VGG
ANGLES = 96  # rotation steps: 3.75 deg, eight per 30 deg ripple of pool5's 12 columns
GRADCAM_DATA = "gradcam.json"  # what callbacks.GradCAM writes at test, beside metrics.json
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
# what each figure reads of a run, to name a run that lacks it
NEEDS = {"rotation": "a 96-angle rotation curve in metrics.json (callbacks.rotation.step_deg=3.75, "
                     "as the quick and paper profiles set)",
         "gradcam_average": f"{GRADCAM_DATA} (callbacks.gradcam, at test)",
         "gradcam_rotation": f"{GRADCAM_DATA} (callbacks.gradcam, at test)"}


def fold_runs(root: Path, model: str, modality: str) -> dict[int, Path]:
    """The finished runs (with ``metrics.json``) of a model on a modality, by fold."""
    out = {}
    for d in sorted((root / model / modality).glob("fold=*")):
        if (d / "metrics.json").is_file():
            out[int(d.name.split("=")[1])] = d
    return out


class Runs:
    """The runs of one table folder: what each wrote at test, and their test splits (loaded
    once per fold and modality, from the data the runs were trained on)."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._splits: dict = {}
        self.lacking: dict[str, list[Path]] = {}  # figure -> runs without its data

    def metrics(self, run: Path) -> dict:
        return json.loads((run / "metrics.json").read_text())

    def rotation(self, run: Path) -> tuple[np.ndarray, np.ndarray] | None:
        """The run's rotation curve at :data:`ANGLES` angles (and 360 again), or None."""
        r = self.metrics(run).get("rotation") or {}
        if len(r.get("angle", ())) != ANGLES + 1:
            self.lacking.setdefault("rotation", []).append(run)
            return None
        return np.asarray(r["angle"], float), np.asarray(r["accuracy"], float)

    def gradcam(self, run: Path, figure: str) -> dict | None:
        """The run's ``gradcam.json``, or None (the run is then noted as lacking it)."""
        path = run / GRADCAM_DATA
        try:
            return json.loads(path.read_text())
        except FileNotFoundError:
            self.lacking.setdefault(figure, []).append(run)
            return None
        except ValueError as exc:
            raise ConfigError(f"{path}: not a readable {GRADCAM_DATA} ({exc})") from None

    def test_split(self, run: Path) -> tuple[torch.Tensor, torch.Tensor]:
        from omegaconf import OmegaConf

        from ..runs.config import datamodule

        m = self.metrics(run)
        cfg = OmegaConf.create(m["config"])
        key = (int(cfg.fold), cfg.data.modality)
        if key not in self._splits:
            dm = datamodule(cfg, on_device=False)
            if m.get("data_fingerprint") and dm.fingerprint() != m["data_fingerprint"]:
                raise ConfigError(f"{run / 'metrics.json'}: trained on data_fingerprint="
                                  f"{m['data_fingerprint']}, but its config now gives "
                                  f"{dm.fingerprint()} (another simulator or data): its scans "
                                  "are not the ones its figure data describe")
            dm.prepare_data()
            dm.setup("test")
            x, y = dm.tensors("test")
            self._splits[key] = (x, y)  # float16 as cached: batches are widened as used
        return self._splits[key]


def rotation_accuracy(net, x: torch.Tensor, y: torch.Tensor, angles: int = ANGLES,
                      batch: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Test accuracy (%) at ``angles`` evenly spaced horizontal rotations, and 360 = 0: the
    callback's sweep (:func:`~mpo_lightning.callbacks.rotation.shift_correct`) on tensors."""
    from ..callbacks.rotation import rotation_shifts, shift_correct

    angle, unique, slot = rotation_shifts(360.0 / angles, x.shape[-1])
    correct = torch.zeros(len(unique))
    with torch.inference_mode():
        for i in range(0, len(y), batch):
            correct += shift_correct(net, x[i:i + batch].float(), y[i:i + batch], unique.tolist())
    return angle, (100.0 * correct[torch.as_tensor(slot)] / max(len(y), 1)).numpy().astype(float)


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
    notes, data = [], {}
    for ax, modality in zip(axes, MODALITIES):
        model = BEST[modality]
        counts, n_folds = confusion_sum(root, model, modality)
        if not n_folds:  # no run yet: an empty panel, and nothing said of it
            ax.set_title(f"{modality}: {model}, no runs", fontsize=9)
            ax.axis("off")
            continue
        data[f"{model}/{modality}"] = {"counts": counts.tolist(), "folds": n_folds}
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
    atomic_write_text(out / "confusion.json", json.dumps(data, indent=1))
    return "; ".join(notes) + "."


def rotation_figure(runs: Runs, out: Path) -> str:
    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharey=True)
    notes, data = [], {}
    curves: dict = {}
    for modality in MODALITIES:
        for model in VARIANTS:
            for run in fold_runs(runs.root, model, modality).values():
                if (curve := runs.rotation(run)) is not None:
                    curves.setdefault((model, modality), []).append(curve)
    if not curves:
        plt.close(fig)
        return ""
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
    notes.append("each run swept its test split at test time with batch norm folded into the "
                 "weights, in its training precision: under bf16 a curve can differ from the table "
                 "at 0 deg by a scan")
    return "; ".join(notes) + "."


def _middle_of(y: torch.Tensor, category: str) -> int | None:
    """The middle scan of a category in a split: the rule the runs' fixed examples follow
    (:func:`~mpo_lightning.viz.gradcam.middle_examples`)."""
    idx = torch.nonzero(y == CATEGORIES.index(category)).flatten()
    return int(idx[len(idx) // 2]) if len(idx) else None


def _up(m, size) -> np.ndarray:
    from ..viz.gradcam import upsample_circular

    return upsample_circular(torch.as_tensor(m, dtype=torch.float32)[None, None], size)[0, 0].numpy()


def gradcam_rotation_figure(runs: Runs, out: Path, fold: int = 0) -> str:
    rows, shown, data = [], 0, {}
    for category in ("coast", "residential"):
        for modality in MODALITIES:
            for model in PAIR:
                run = fold_runs(runs.root, model, modality).get(fold)
                if run is None or (g := runs.gradcam(run, "gradcam_rotation")) is None:
                    continue
                entry = next((e for e in g["examples"] if e["class"] == CATEGORIES.index(category)), None)
                if entry is None:
                    continue
                x, y = runs.test_split(run)
                scan = x[entry["index"]].float()
                if int(y[entry["index"]]) != entry["class"] or \
                        not np.isclose(float(scan.double().sum()), entry["scan_sum"], rtol=1e-4):
                    raise ConfigError(f"{run / GRADCAM_DATA}: its {category} example (scan "
                                      f"{entry['index']} of the test split) is not that scan of the "
                                      "data it was loaded with")
                row = []
                for shift, pred, m in zip(entry["shifts"], entry["pred"], entry["relu"][""]):
                    cam = _up(m, scan.shape[-2:])
                    row.append((torch.roll(scan, shift, -1)[0].numpy(), cam / (cam.max() + 1e-8),
                                f"{category} {modality}, {model} -> {CATEGORIES[pred]}"))
                rows.append(row)
                shown += sum(p == entry["class"] for p in entry["pred"])
                data[f"{model}/{modality}/{category}"] = {"index": entry["index"], "pred": entry["pred"]}
    if not rows:
        return ""
    fig = grid(rows, col_titles=["0 deg", "90 deg", "180 deg", "270 deg"],
               suptitle=f"Grad-CAM of rotated test scans (fold {fold})")
    _save_both(fig, out, "gradcam_rotation")
    atomic_write_text(out / "gradcam_rotation.json", json.dumps(data, indent=1))
    return f"{shown} of {4 * len(rows)} rotated scans classified correctly."


def gradcam_sums(runs: Runs, model: str, modality: str) -> dict | None:
    """The Grad-CAM sums (:func:`~mpo_lightning.viz.gradcam.class_maps`) of every fold's
    ``gradcam.json``, added up: the folds' average is over all their correct scans."""
    from ..viz.gradcam import from_json

    total = None
    for run in fold_runs(runs.root, model, modality).values():
        if (g := runs.gradcam(run, "gradcam_average")) is None:
            continue
        maps = from_json(g)
        total = maps if total is None else {
            "relu": {s: total["relu"][s] + maps["relu"][s] for s in maps["relu"]},
            "signed": {s: total["signed"][s] + maps["signed"][s] for s in maps["signed"]},
            "counts": total["counts"] + maps["counts"],
            "zero_scores": total["zero_scores"] + maps["zero_scores"]}
    return total


def gradcam_average_figure(runs: Runs, out: Path, size: tuple[int, int] = (32, 384)) -> str:
    from ..viz.gradcam import class_averages, upsampled

    notes = []
    for modality in MODALITIES:
        rows, summaries = [], {}
        averages = {model: class_averages(upsampled(total, size), CATEGORIES)
                    for model in PAIR if (total := gradcam_sums(runs, model, modality)) is not None}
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
    return "; ".join(notes) + "." if notes else ""


def example_folds(root: Path) -> list[int]:
    """The folds the examples come from: the first and the middle one of the baseline's runs
    (two different test sets), by a rule that does not depend on what the runs learned."""
    folds = sorted(fold_runs(root, "vgg", "depth"))
    return folds[:1] + folds[len(folds) // 2:][:1] if len(folds) > 1 else folds


def examples_figure(runs: Runs, out: Path) -> str:
    """Two scans per category from two different sets (the test sets of two folds), each
    from the middle of its set's scans, depth above reflectance."""
    picks = example_folds(runs.root)
    rows, scans = [], {}
    for name in CATEGORIES:
        row = []
        for fold in picks:
            x, y = runs.test_split(fold_runs(runs.root, "vgg", "depth")[fold])
            refl = fold_runs(runs.root, "vgg", "reflectance").get(fold)
            xr = runs.test_split(refl)[0] if refl else None
            i = _middle_of(y, name)
            if i is None:
                continue
            scans.setdefault(name, []).append({"fold": fold, "index": i,
                                               "scan_sum": float(x[i].double().sum())})
            row.append((x[i, 0].float().numpy(), None, f"{name}, depth (set {fold}, scan {i})"))
            if xr is not None:
                row.append((xr[i, 0].float().numpy(), None, f"{name}, reflectance (set {fold})"))
        rows.append(row)
    fig = grid(rows, suptitle="Examples from two different sets of each category")
    _save_both(fig, out, "examples")
    # which scans: the folds are the ledger's, the indices and sums tie them to the data
    atomic_write_text(out / "examples.json", json.dumps({"folds": picks, "scans": scans}, indent=1))
    return f"scans from the test sets of folds {' and '.join(map(str, picks))} (different sets)."


def _named(runs: list[Path], root: Path) -> str:
    """Runs as ``model/modality folds 0,1,2``, grouped."""
    groups: dict[str, list[str]] = {}
    for run in runs:
        model_modality = "/".join(run.relative_to(root).parts[:2])
        groups.setdefault(model_modality, []).append(run.name.split("=")[1])
    return "; ".join(f"{k} fold{'s' * (len(v) > 1)} {','.join(v)}" for k, v in groups.items())


def make(root: Path, out: Path) -> Path:
    """Every figure from what the runs under ``root`` (``<outputs>/<table folder>``, or a
    results ledger's) wrote at test, into ``out``, and ``README.md``, rewritten after each
    figure, so that an interrupted run leaves the figures it drew. No checkpoint is read."""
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
    notes: dict[str, str] = {}
    drawn: set[str] = set()
    for key, draw in steps.items():
        for f in files[key]:  # an earlier drawing's files: this one writes what it can
            for suffix in (".png", ".pdf", ".json"):
                (out / f"{f}{suffix}").unlink(missing_ok=True)
        note = draw()
        lacking = runs.lacking.get(key, [])
        if lacking:
            log.warning("figure %s: %d runs lack %s: %s", key, len(lacking), NEEDS[key],
                        _named(lacking, root))
        if note:
            drawn.add(key)
            notes[key] = note + (f" Left out: {len(lacking)} runs that lack {NEEDS[key]}."
                                 if lacking else "")
        else:
            notes[key] = (f"not drawn: no run under `{root.name}` has {NEEDS.get(key, 'its data')}"
                          + (f" (lacking: {_named(lacking, root)})." if lacking else "."))
        lines = [f"# The paper's result figures, from the runs under `{root.name}`", ""]
        for name, caption in CAPTIONS.items():
            lines += [f"## {name}", "", f"Paper: *{caption}*", ""]
            if name not in notes:
                lines += ["Ours: not drawn yet.", ""]
                continue
            lines += [f"Ours: {notes[name]}", ""]
            if name in drawn:
                lines += [f"![{f}]({f}.png) ([PDF]({f}.pdf))" for f in files[name]
                          if (out / f"{f}.png").is_file()] + [""]
        atomic_write_text(out / "README.md", "\n".join(lines))
        if key in drawn:
            log.info("figure %s written to %s", key, out)
    return out
