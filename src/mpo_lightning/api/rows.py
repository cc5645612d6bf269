"""The rows of ``predict``: every input scan and every rotation of an input recording
classified in batches, one row each (as predict's CSV), with the smoothed category along a
recording and, for labelled inputs, the label and whether the model got it."""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from ..core.errors import ConfigError
from ..data.inputs import expand_inputs, read_input, recording_inputs
from ..data.labels import read_scan_labels
from ..data.recordings import is_recording
from ..data.sensors import make_sensor
from ..viz.timeline import UNKNOWN, ood_score
from ..viz.timeline import smooth as smooth_probabilities


@dataclass
class Drive:
    """A recording's rows (one per rotation) and their probabilities, smoothed as asked."""
    recording: Path
    rows: list[dict]
    smoothed: np.ndarray = field(repr=False)


def resolve_inputs(inputs, labels: str | Path | None = None, sensor=None
                   ) -> tuple[list[Path], dict, Callable]:
    """What ``predict`` classifies: the files of ``inputs`` (a file, folder or glob, or a list of
    them; None: the labels CSV's files), the labelled scans (resolved path ->
    :class:`~mpo_lightning.data.labels.Labelled`) and ``sensor_of(path)``: the sensor the CSV
    names for a file, else ``sensor`` (a preset; None: the model's own)."""
    labelled = {item.path: item for item in read_scan_labels(labels)} if labels else {}
    default = make_sensor(sensor) if sensor is not None else None  # a bad name: now
    specs = [] if inputs is None else [inputs] if isinstance(inputs, (str, Path)) else list(inputs)
    files = ([f for spec in specs for f in expand_inputs(str(spec))] if specs
             else [item.shown for item in labelled.values()])

    def sensor_of(path):
        item = labelled.get(Path(path).resolve())
        return make_sensor(item.sensor) if item and item.sensor else default

    return files, labelled, sensor_of


def predict_rows(predictor: Callable[[torch.Tensor], torch.Tensor], hp: dict, files: list[Path],
                 sensor_of: Callable = lambda f: None, batch_size: int = 16, every_n: int = 1,
                 topic: str | None = None, smooth: str = "none", stickiness: float = 0.95,
                 alpha: float = 0.3, labelled: dict | None = None, abstain: float | None = None
                 ) -> tuple[list[dict], list[Drive]]:
    """The rows of ``files`` (scans first, in order, then each recording's rotations) and the
    drives of the recordings. ``predictor``: inputs -> class probabilities
    (:func:`mpo_lightning.models.inference.load_predictor`); ``sensor_of(path)``: the sensor
    a file is projected with (None: the model's own); ``labelled``: resolved path ->
    :class:`~mpo_lightning.data.labels.Labelled`, adds ``label`` and ``correct``. Each row has
    ``confidence`` (the top probability) and ``ood`` (:func:`~mpo_lightning.viz.timeline.ood_score`);
    ``abstain``: where ``ood`` is above it the category is ``unknown`` (the probabilities stay),
    and along a recording that rotation adds no evidence to the smoothing."""
    names = list(hp["class_names"])
    smooth_probabilities(np.zeros((0, len(names))), smooth)  # a bad smooth= fails before any work
    abstain = check_abstain(abstain)
    rows, probs_of = [], []

    def classify(names_in: list[str], x: torch.Tensor, times=None) -> None:
        probs = predictor(x)
        probs_of.extend(probs.numpy())
        ood = ood_score(probs.numpy())
        for f, t, p, o in zip(names_in, times or [None] * len(names_in), probs.tolist(), ood):
            answer = names[max(range(len(p)), key=p.__getitem__)]
            rows.append({"file": f, "time": "" if t is None else round(float(t), 6),
                         "category": UNKNOWN if abstain is not None and o > abstain else answer,
                         "category_smoothed": "", "confidence": round(max(p), 6),
                         "ood": round(float(o), 6),
                         **{f"p_{n}": round(v, 6) for n, v in zip(names, p)}})

    scans = [f for f in files if not is_recording(f)]
    drives = []
    # Reading and projecting overlaps with the forward passes (I/O and NumPy release the GIL).
    with ThreadPoolExecutor(max_workers=2) as pool, tqdm(desc="predict", unit="scan") as bar:
        for start in range(0, len(scans), batch_size):
            chunk = scans[start:start + batch_size]
            classify([str(f) for f in chunk],
                     torch.stack(list(pool.map(lambda f: read_input(f, hp, sensor_of(f)), chunk))))
            bar.update(len(chunk))
        for recording in (f for f in files if is_recording(f)):  # one row per rotation: <file>#<k>
            first = len(rows)
            share = _ThreadShare()
            try:
                for names_in, x, times, reader_s in _recording_batches(
                        recording, hp, every_n, topic, batch_size, sensor_of(recording)):
                    start = time.perf_counter()
                    classify(names_in, x, times)
                    share.update(reader_s, time.perf_counter() - start)
                    bar.update(len(names_in))
            finally:
                share.restore()
            informative = np.array([r["category"] != UNKNOWN for r in rows[first:]], bool)
            smoothed = smooth_probabilities(np.array(probs_of[first:]).reshape(-1, len(names)),
                                            smooth, stickiness, alpha, informative)
            if smooth != "none":  # the belief abstains as a scan does, on its own ood
                for row, p, o in zip(rows[first:], smoothed, ood_score(smoothed)):
                    row["category_smoothed"] = (UNKNOWN if abstain is not None and o > abstain
                                                else names[int(p.argmax())])
            drives.append(Drive(Path(recording), rows[first:], smoothed))
    # a recording's rows have a time, and smoothing a smoothed category: columns only then
    drop = {k for k, wanted in (("time", bool(drives)), ("category_smoothed", smooth != "none"))
            if not wanted}
    rows = [{k: v for k, v in r.items() if k not in drop} for r in rows]
    if labelled:
        rows = [_scored(r, labelled) for r in rows]
    return rows, drives


def check_abstain(abstain) -> float | None:
    """``abstain=``: none, or an ``ood`` threshold in [0, 1]."""
    if abstain in (None, "", "none"):
        return None
    try:
        value = float(abstain)
    except (TypeError, ValueError):
        value = -1.0
    if not 0.0 <= value <= 1.0:
        raise ConfigError(f"abstain={abstain!r}: none, or an ood threshold in [0, 1] (the "
                          "scan's normalised entropy; docs/sim-to-real.md gives what each keeps)")
    return value


def _scored(row: dict, labelled: dict) -> dict:
    """The row with its ``label`` and ``correct`` after its category (empty where the labels
    do not name the file, and ``correct`` empty where the model abstained; a recording's
    rotations take the recording's label)."""
    item = labelled.get(Path(row["file"].split("#")[0]).resolve())
    head = {k: v for k, v in row.items() if k in ("file", "time", "category", "category_smoothed")}
    head["label"] = item.category if item else ""
    abstained = row["category"] == UNKNOWN
    head["correct"] = "" if item is None or abstained else int(row["category"] == item.category)
    return {**head, **{k: v for k, v in row.items() if k not in head}}


def confusion(rows: list[dict], names: list[str]) -> tuple[np.ndarray, list[float]]:
    """The labelled rows' confusion matrix (rows: true category) and each one's probability
    of its true category."""
    k = len(names)
    matrix, p_true = np.zeros((k, k), int), []
    for r in rows:
        if r.get("label") and r["category"] != UNKNOWN:
            matrix[names.index(r["label"]), names.index(r["category"])] += 1
        if r.get("label"):
            p_true.append(r[f"p_{r['label']}"])
    return matrix, p_true


def score_lines(rows: list[dict], names: list[str]) -> list[str]:
    """The labelled rows' accuracy, mean probability of the true class and confusion matrix
    (rows: true category), as ``predict`` prints them."""
    matrix, p_true = confusion(rows, names)
    n = len(p_true)
    if not n:
        return ["labels: none of the inputs is in the labels CSV"]
    right, answered = int(np.trace(matrix)), int(matrix.sum())
    abstained = (f"; right {right}, wrong {answered - right}, abstained {n - answered} (unknown)"
                 if answered < n else "")
    return [f"labelled scans: {n} of {len(rows)}; accuracy {right}/{n} "
            f"({100 * right / n:.1f} %){abstained}; mean p(true) {np.mean(p_true):.3f}",
            *confusion_lines(matrix, names)]


def confusion_lines(matrix: np.ndarray, names: list[str]) -> list[str]:
    """A confusion matrix (rows: true category) as text, the categories with no scan left out."""
    width = max(len(c) for c in names)
    short = [c.replace("parking_", "p_")[:6] for c in names]
    return ["confusion (rows: true, columns: predicted)",
            f"{'':{width}} " + " ".join(f"{c:>6}" for c in short),
            *(f"{c:{width}} " + " ".join(f"{v:6d}" for v in row)
              for c, row in zip(names, matrix) if row.sum())]


def write_rows(rows: list[dict], out: str | Path) -> None:
    """``predict``'s CSV of the rows, written atomically."""
    import csv
    import io

    from ..core.io import atomic_write_text

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(out, buf.getvalue())


class _RecordingBatches(torch.utils.data.IterableDataset):
    """A recording's rotations, decoded and projected, ``bs`` at a time: (names, inputs,
    times, the CPU seconds the batch took), or the error that stopped it, handed over as an
    item so that the consumer raises it as itself (a DataLoader worker's own errors come back
    re-typed, traceback in the message)."""

    def __init__(self, path: Path, hp: dict, every_n: int, topic: str | None, bs: int, sensor=None):
        super().__init__()
        self.path, self.hp, self.every_n, self.topic, self.bs = path, hp, every_n, topic, bs
        self.sensor = sensor

    def __iter__(self):
        batch = []
        cpu = time.process_time()  # this worker's own CPU seconds a batch, not its waits
        try:
            for item in recording_inputs(self.path, self.hp, self.every_n, self.topic, self.sensor):
                batch.append(item)
                if len(batch) == self.bs:
                    yield _stacked(batch, time.process_time() - cpu)
                    batch, cpu = [], time.process_time()
            if batch:
                yield _stacked(batch, time.process_time() - cpu)
        except Exception as exc:
            yield exc


def _recording_batches(path: Path, hp: dict, every_n: int, topic: str | None, bs: int,
                       sensor=None):
    """Batches of a recording read in one worker process, a few batches ahead: decoding and
    projection (Python and NumPy, GIL-bound) run beside the forward passes instead of taking
    turns with them (the bench's stream here, in one session: 102-106 rotations/s with a
    reader thread, 138 with this process)."""
    loader = torch.utils.data.DataLoader(_RecordingBatches(path, hp, every_n, topic, bs, sensor),
                                         batch_size=None, num_workers=1, prefetch_factor=4,
                                         collate_fn=_as_is)
    for item in loader:
        if isinstance(item, BaseException):
            raise item
        yield item


def _as_is(item):
    return item


class _ThreadShare:
    """Torch's threads for the forward passes while a reader process decodes a recording: one
    fewer where the reader is the slower side, all of them where the forward is. A forward
    thread that shares its core with the reader is slow, and the others wait for it (2 cores,
    bf16 on the AMX Xeon, reader-bound: 109 rotations/s with 2 threads, 132 with 1); but where
    the forward is the slower side, a core left to a reader that needs a third of it is lost
    (fp32 on a 2-core AVX-512 Xeon without fast bf16: 14 scans/s with 1 thread, 20 with 2).
    Decided batch by batch from the reader's CPU seconds and the forward's wall seconds (an
    exported model's threads are ONNX Runtime's: they are not changed)."""

    def __init__(self):
        self.threads = torch.get_num_threads()
        self.fewer = False

    def update(self, reader_s: float, forward_s: float) -> None:
        if self.fewer:  # its forward on all threads would take about this long
            forward_s *= (self.threads - 1) / self.threads
        fewer = self.threads > 1 and reader_s > forward_s
        if fewer != self.fewer:
            torch.set_num_threads(self.threads - 1 if fewer else self.threads)
            self.fewer = fewer

    def restore(self) -> None:
        torch.set_num_threads(self.threads)


def _stacked(batch: list[tuple], cpu_s: float) -> tuple[list[str], torch.Tensor, list, float]:
    return [b[0] for b in batch], torch.stack([b[1] for b in batch]), [b[2] for b in batch], cpu_s
