"""``python -m mpo_lightning.predict ckpt=<file> input=<file, dir or glob> out=<csv>``: the
category and class probabilities of every scan, batched, with a progress bar. ``ckpt`` is a
checkpoint or a model exported to ONNX (``python -m mpo_lightning.export``)."""

from __future__ import annotations

import csv
import io
from concurrent.futures import ThreadPoolExecutor

import torch
from tqdm.auto import tqdm

from .core.cli import parse_key_values, run_tool, truthy
from .core.io import atomic_write_text
from .data.inputs import expand_inputs, read_input, recording_inputs
from .data.recordings import is_recording
from .models.inference import load_predictor

USAGE = __doc__.strip() + """
  optional: batch_size=64 precision=auto (bf16 where the processor does bf16 fast; bf16, 32)
  input may be or hold recordings (.pcap, .bag, ROS 2 bags): one row per rotation, <file>#<k>,
  of every every_n=1-th rotation, from a bag's topic= (its only PointCloud2 topic by default)
  trust_checkpoint=true: unpickle a checkpoint that wants more than our own types (runs its code)"""


def predict(argv: list[str]) -> list[dict]:
    args = parse_key_values(argv, ("ckpt", "input", "out"),
                            {"batch_size": "64", "precision": "auto", "every_n": "1", "topic": None,
                             "trust_checkpoint": "false"},
                            USAGE)
    predictor, hp = load_predictor(args["ckpt"], args["precision"],
                                   truthy(args["trust_checkpoint"], "trust_checkpoint"))
    names = list(hp["class_names"])
    files = expand_inputs(args["input"])
    bs = int(args["batch_size"])
    rows = []

    def classify(names_in: list[str], x: torch.Tensor) -> None:
        probs = predictor(x)
        for f, p in zip(names_in, probs.tolist()):
            rows.append({"file": f, "category": names[max(range(len(p)), key=p.__getitem__)],
                         **{f"p_{n}": round(v, 6) for n, v in zip(names, p)}})

    scans = [f for f in files if not is_recording(f)]
    # Reading and projecting overlaps with the forward passes (I/O and NumPy release the GIL).
    with ThreadPoolExecutor(max_workers=2) as pool, tqdm(desc="predict", unit="scan") as bar:
        for start in range(0, len(scans), bs):
            chunk = scans[start:start + bs]
            classify([str(f) for f in chunk], torch.stack(list(pool.map(lambda f: read_input(f, hp), chunk))))
            bar.update(len(chunk))
        for recording in (f for f in files if is_recording(f)):  # one row per rotation: <file>#<k>
            batch = []
            for item in recording_inputs(recording, hp, int(args["every_n"]), args["topic"]):
                batch.append(item)
                if len(batch) == bs:
                    classify(*_stacked(batch))
                    bar.update(len(batch))
                    batch = []
            if batch:
                classify(*_stacked(batch))
                bar.update(len(batch))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(args["out"], buf.getvalue())
    print(f"wrote {len(rows)} predictions to {args['out']}")
    return rows


def _stacked(batch: list[tuple[str, torch.Tensor]]) -> tuple[list[str], torch.Tensor]:
    return [name for name, _ in batch], torch.stack([x for _, x in batch])


def main() -> None:
    run_tool(predict)


if __name__ == "__main__":
    main()
