"""``python -m mpo_lightning.predict ckpt=<file> input=<file, dir or glob> out=<csv>``: the
category and class probabilities of every scan, batched, with a progress bar. ``ckpt`` is a
checkpoint or a model exported to ONNX (``python -m mpo_lightning.export``). With
``labels=<csv>`` (``file,category[,sensor]``, paths relative to the CSV) it also scores the
model: accuracy, mean probability of the true class and the confusion matrix, printed, and
``label`` and ``correct`` in each row of the output."""

from __future__ import annotations

import csv
import io
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from .core.cli import parse_key_values, run_tool, truthy
from .core.errors import ConfigError
from .core.io import atomic_write_text
from .data.inputs import expand_inputs, read_input, recording_inputs
from .data.labels import read_scan_labels
from .data.recordings import is_recording
from .data.sensors import make_sensor
from .models.inference import load_predictor
from .viz.timeline import smooth, timeline_figure

USAGE = __doc__.strip() + """
  optional: batch_size=16 precision=auto (bf16 where the processor does bf16 fast; bf16, 32)
  labels=<csv>: the scans to score (input= may then be left out: the CSV's files); a row's
  sensor column names its sensor preset; sensor=<preset> (hdl32e, hdl64e, vlp16, vlp32c,
  os1-32, os1-64, os1-128) is the sensor of every input that the CSV does not name (default:
  the checkpoint's own): its rings and field of view are read and resampled to the model's rows
  adapt=bn: batch norm's statistics re-estimated, layer by layer, on the unlabelled scans of
  adapt_on=<file, dir, glob or recording> (default: the inputs themselves, which is
  transductive and said so) before predicting; adapt_layers=conv (the batch norms after a
  convolution), all (fc1's too, one value per scan: needs many scans) or k (the first k after
  a convolution: the sensor's statistics, not the place's). No label is read.
  input may be or hold recordings (.pcap, .bag, ROS 2 bags): one row per rotation, <file>#<k>,
  of every every_n=1-th rotation, from a bag's topic= (its only PointCloud2 topic by default)
  a recording's rows carry their time, and its timeline figure is written beside out
  (<out>_<recording>_timeline.png); smooth=none|ema|hmm filters the probabilities along it
  (hmm: sticky forward filter, stickiness=0.95; ema: alpha=0.3) into category_smoothed
  trust_checkpoint=true: unpickle a checkpoint that wants more than our own types (runs its code)"""


def predict(argv: list[str]) -> list[dict]:
    args = parse_key_values(argv, ("ckpt", "out"),
                            {"input": None, "labels": None, "sensor": None, "adapt": "none",
                             "adapt_on": None, "adapt_layers": "conv", "batch_size": "16",
                             "precision": "auto", "every_n": "1", "topic": None,
                             "trust_checkpoint": "false", "smooth": "none", "stickiness": "0.95",
                             "alpha": "0.3"},
                            USAGE)
    if not args["input"] and not args["labels"]:
        raise ConfigError(f"input= is required (or labels=<csv>, whose files are the input)\n{USAGE}")
    labelled = {item.path: item for item in read_scan_labels(args["labels"])} if args["labels"] else {}
    default_sensor = make_sensor(args["sensor"]) if args["sensor"] else None  # a bad name: now
    files = expand_inputs(args["input"]) if args["input"] else [i.shown for i in labelled.values()]

    def sensor_of(path: Path):
        item = labelled.get(Path(path).resolve())
        return make_sensor(item.sensor) if item and item.sensor else default_sensor

    adapt = _adaptation(args, files, sensor_of)
    predictor, hp = load_predictor(args["ckpt"], args["precision"],
                                   truthy(args["trust_checkpoint"], "trust_checkpoint"), adapt)
    names = list(hp["class_names"])
    bs = int(args["batch_size"])
    method = args["smooth"]
    smooth(np.zeros((0, len(names))), method)  # a bad smooth= fails before any work
    rows, probs_of = [], []

    def classify(names_in: list[str], x: torch.Tensor, times=None) -> None:
        probs = predictor(x)
        probs_of.extend(probs.numpy())
        for f, t, p in zip(names_in, times or [None] * len(names_in), probs.tolist()):
            rows.append({"file": f, "time": "" if t is None else round(float(t), 6),
                         "category": names[max(range(len(p)), key=p.__getitem__)],
                         "category_smoothed": "",
                         **{f"p_{n}": round(v, 6) for n, v in zip(names, p)}})

    scans = [f for f in files if not is_recording(f)]
    figures = []
    # Reading and projecting overlaps with the forward passes (I/O and NumPy release the GIL).
    with ThreadPoolExecutor(max_workers=2) as pool, tqdm(desc="predict", unit="scan") as bar:
        for start in range(0, len(scans), bs):
            chunk = scans[start:start + bs]
            classify([str(f) for f in chunk],
                     torch.stack(list(pool.map(lambda f: read_input(f, hp, sensor_of(f)), chunk))))
            bar.update(len(chunk))
        for recording in (f for f in files if is_recording(f)):  # one row per rotation: <file>#<k>
            first = len(rows)
            share = _ThreadShare()
            try:
                for names_in, x, times, reader_s in _recording_batches(
                        recording, hp, int(args["every_n"]), args["topic"], bs, sensor_of(recording)):
                    start = time.perf_counter()
                    classify(names_in, x, times)
                    share.update(reader_s, time.perf_counter() - start)
                    bar.update(len(names_in))
            finally:
                share.restore()
            figures.append(_along_the_drive(recording, rows[first:], np.array(probs_of[first:]),
                                            names, args))
    # a recording's rows have a time, and smoothing a smoothed category: columns only then
    drop = {k for k, wanted in (("time", bool(figures)), ("category_smoothed", method != "none"))
            if not wanted}
    rows = [{k: v for k, v in r.items() if k not in drop} for r in rows]
    if labelled:
        rows = _scored(rows, labelled, names)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(args["out"], buf.getvalue())
    print(f"wrote {len(rows)} predictions to {args['out']}"
          + (f"; timelines: {', '.join(str(f) for f in figures)}" if figures else ""))
    return rows


def _adaptation(args: dict, files: list[Path], sensor_of):
    """``adapt=``'s ``(net, hp) -> net``, or None: batch norm re-estimated on ``adapt_on``'s
    scans (or the inputs'), each read as an input is, every rotation of a recording."""
    if args["adapt"] == "none":
        return None
    if args["adapt"] != "bn":
        raise ConfigError(f"adapt={args['adapt']}: none or bn")
    layers = args["adapt_layers"]
    if layers not in ("conv", "all") and not layers.isdigit():
        raise ConfigError(f"adapt_layers={layers}: conv, all or a number k (the first k)")
    from .models.adapt import adapt_batchnorm

    source = expand_inputs(args["adapt_on"]) if args["adapt_on"] else files

    def adapt(net, hp):
        scans = []
        for f in source:
            if is_recording(f):
                scans += [x for _, x, _ in recording_inputs(f, hp, int(args["every_n"]), args["topic"],
                                                             sensor_of(f))]
            else:
                scans.append(read_input(f, hp, sensor_of(f)))
        where = args["adapt_on"] or "the inputs themselves (transductive: the scans under test)"
        print(f"adapt=bn: batch norm ({args['adapt_layers']} layers) re-estimated on {len(scans)} "
              f"unlabelled scans of {where}")
        return adapt_batchnorm(net, torch.stack(scans), layers if not layers.isdigit() else int(layers))

    return adapt


def _scored(rows: list[dict], labelled: dict, names: list[str]) -> list[dict]:
    """Each row with its ``label`` and ``correct`` (empty where the labels CSV does not name
    the file; a recording's rotations take the recording's label); prints the accuracy, the
    mean probability of the true class and the confusion matrix (rows: true category)."""
    out, k = [], len(names)
    confusion = np.zeros((k, k), int)
    p_true = []
    for r in rows:
        item = labelled.get(Path(r["file"].split("#")[0]).resolve())
        scored = {key: v for key, v in r.items() if not key.startswith("p_")}
        scored["label"] = item.category if item else ""
        scored["correct"] = "" if item is None else int(r["category"] == item.category)
        out.append({**scored, **{key: v for key, v in r.items() if key.startswith("p_")}})
        if item is not None:
            confusion[names.index(item.category), names.index(r["category"])] += 1
            p_true.append(r[f"p_{item.category}"])
    n = int(confusion.sum())
    if not n:
        print("labels: none of the inputs is in the labels CSV")
        return out
    print(f"labelled scans: {n} of {len(rows)}; accuracy {np.trace(confusion)}/{n} "
          f"({100 * np.trace(confusion) / n:.1f} %); mean p(true) {np.mean(p_true):.3f}")
    width = max(len(c) for c in names)
    short = [c.replace("parking_", "p_")[:6] for c in names]
    print(f"confusion (rows: true, columns: predicted)\n{'':{width}} "
          + " ".join(f"{c:>6}" for c in short))
    for c, row in zip(names, confusion):
        if row.sum():
            print(f"{c:{width}} " + " ".join(f"{v:6d}" for v in row))
    return out


def _along_the_drive(recording: Path, rows: list[dict], probs: np.ndarray, names: list[str],
                     args: dict) -> Path:
    """The smoothed category of each rotation (into ``rows``) and the drive's timeline figure,
    ``<out>_<recording>_timeline.png`` (time from the recording's start; rotation index where
    it has no times)."""
    from .viz.figures import plt, save

    method = args["smooth"]
    smoothed = smooth(probs, method, float(args["stickiness"]), float(args["alpha"]))
    for row, p in zip(rows, smoothed):
        if method != "none":
            row["category_smoothed"] = names[int(p.argmax())]
    times = np.array([r["time"] if r["time"] != "" else np.nan for r in rows], float)
    timed = len(times) and np.isfinite(times).all()
    times = times - times[0] if timed else np.arange(len(rows), dtype=float)
    title = f"{Path(recording).name}: {len(rows)} rotations"
    title += f", smoothed ({method})" if method != "none" else ""
    fig = timeline_figure(times, smoothed, names, smoothed.argmax(1), title,
                          "time [s]" if timed else "rotation")
    out = Path(args["out"])
    path = save(fig, out.with_name(f"{out.stem}_{Path(recording).name.replace('.', '_')}_timeline.png"))
    plt.close(fig)
    return path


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


def main() -> None:
    run_tool(predict)


if __name__ == "__main__":
    main()
