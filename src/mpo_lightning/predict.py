"""``python -m mpo_lightning.predict ckpt=<file> input=<file, dir or glob> out=<csv>``: the
category and class probabilities of every scan, batched, with a progress bar. ``ckpt`` is a
checkpoint or a model exported to ONNX (``python -m mpo_lightning.export``). With
``labels=<csv>`` (``file,category[,sensor]``, paths relative to the CSV) it also scores the
model: accuracy, mean probability of the true class and the confusion matrix, printed, and
``label`` and ``correct`` in each row of the output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .api.rows import check_abstain, predict_rows, resolve_inputs, score_lines, write_rows
from .core.cli import parse_key_values, run_tool, truthy
from .core.errors import ConfigError
from .data.inputs import expand_inputs, read_input, recording_inputs
from .data.recordings import is_recording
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
  every row has confidence (the top probability) and ood (its normalised entropy, 0-1: high
  where the model should not be trusted); abstain=<threshold> answers unknown where ood is
  above it (the probabilities stay), counted apart in the labels summary; along a recording
  an unknown rotation adds no evidence to smooth=, whose belief abstains on the same rule
  trust_checkpoint=true: unpickle a checkpoint that wants more than our own types (runs its code)"""


def predict(argv: list[str]) -> list[dict]:
    args = parse_key_values(argv, ("ckpt", "out"),
                            {"input": None, "labels": None, "sensor": None, "adapt": "none",
                             "adapt_on": None, "adapt_layers": "conv", "batch_size": "16",
                             "precision": "auto", "every_n": "1", "topic": None,
                             "trust_checkpoint": "false", "smooth": "none", "stickiness": "0.95",
                             "alpha": "0.3", "abstain": "none"},
                            USAGE)
    if not args["input"] and not args["labels"]:
        raise ConfigError(f"input= is required (or labels=<csv>, whose files are the input)\n{USAGE}")
    files, labelled, sensor_of = resolve_inputs(args["input"] or None, args["labels"], args["sensor"] or None)
    smooth(np.zeros((0, 1)), args["smooth"])  # a bad smooth= fails before the model loads
    adapt = _adaptation(args, files, sensor_of)
    predictor, hp = load_predictor(args["ckpt"], args["precision"],
                                   truthy(args["trust_checkpoint"], "trust_checkpoint"), adapt)
    names = list(hp["class_names"])
    rows, drives = predict_rows(predictor, hp, files, sensor_of, int(args["batch_size"]),
                                int(args["every_n"]), args["topic"], args["smooth"],
                                float(args["stickiness"]), float(args["alpha"]), labelled,
                                check_abstain(args["abstain"]))
    figures = [_timeline(drive, names, args) for drive in drives]
    if labelled:
        print("\n".join(score_lines(rows, names)))
    write_rows(rows, args["out"])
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


def _timeline(drive, names: list[str], args: dict) -> Path:
    """A drive's timeline figure, ``<out>_<recording>_timeline.png`` (time from the
    recording's start; rotation index where it has no times)."""
    from .viz.figures import plt, save

    method, rows = args["smooth"], drive.rows
    times = np.array([r["time"] if r["time"] != "" else np.nan for r in rows], float)
    timed = len(times) and np.isfinite(times).all()
    times = times - times[0] if timed else np.arange(len(rows), dtype=float)
    title = f"{drive.recording.name}: {len(rows)} rotations"
    title += f", smoothed ({method})" if method != "none" else ""
    key = "category_smoothed" if method != "none" else "category"
    chosen = np.array([names.index(r[key]) if r[key] in names else -1 for r in rows])  # -1: unknown
    fig = timeline_figure(times, drive.smoothed, names, chosen, title,
                          "time [s]" if timed else "rotation")
    out = Path(args["out"])
    path = save(fig, out.with_name(f"{out.stem}_{drive.recording.name.replace('.', '_')}_timeline.png"))
    plt.close(fig)
    return path


def main() -> None:
    run_tool(predict)


if __name__ == "__main__":
    main()
