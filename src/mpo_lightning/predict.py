"""``python -m mpo_lightning.predict ckpt=<file> input=<file, dir or glob> out=<csv>``: the
category and class probabilities of every scan, batched, with a progress bar."""

from __future__ import annotations

import csv
import io
from concurrent.futures import ThreadPoolExecutor

import torch
from tqdm.auto import tqdm

from .core.cli import parse_key_values, run_tool
from .core.io import atomic_write_text
from .data.inputs import expand_inputs, read_input
from .models.inference import (
    forward,
    inference_dtype,
    load_model,
    prepare_for_inference,
    probabilities,
)

USAGE = __doc__.strip() + """
  optional: batch_size=64 precision=auto (bf16 where the processor does bf16 fast; bf16, 32)"""


def predict(argv: list[str]) -> list[dict]:
    args = parse_key_values(argv, ("ckpt", "input", "out"), {"batch_size": "64", "precision": "auto"},
                      USAGE)
    dtype = inference_dtype(args["precision"])
    net, hp = load_model(args["ckpt"])
    net = prepare_for_inference(net, dtype)
    names = list(hp["class_names"])
    files = expand_inputs(args["input"])
    bs = int(args["batch_size"])
    rows = []
    # Reading and projecting overlaps with the forward passes (I/O and NumPy release the GIL).
    with ThreadPoolExecutor(max_workers=2) as pool, tqdm(total=len(files), desc="predict",
                                                         unit="scan") as bar:
        for start in range(0, len(files), bs):
            chunk = files[start:start + bs]
            x = torch.stack(list(pool.map(lambda f: read_input(f, hp), chunk)))
            out = forward(net, x)
            probs = probabilities(out, hp["model_name"])
            for f, p in zip(chunk, probs.tolist()):
                rows.append({"file": str(f), "category": names[max(range(len(p)), key=p.__getitem__)],
                             **{f"p_{n}": round(v, 6) for n, v in zip(names, p)}})
            bar.update(len(chunk))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(args["out"], buf.getvalue())
    print(f"wrote {len(rows)} predictions to {args['out']}")
    return rows


def main() -> None:
    run_tool(predict)


if __name__ == "__main__":
    main()
