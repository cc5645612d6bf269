"""int8 recipes, measured (issue 55): for each checkpoint, its fp32 export quantized by each
recipe (calibration method and percentile, 7-bit weights, layers kept in fp32, how many
calibration scans), then compared with fp32 on scans of a development world the model never
trained on (``--dev-sim-seed``: the checkpoint's own data recipe, another simulator seed),
on its own fold's held-out scans and on labelled real scans (``--probe``), with each
recipe's latency at batch 1 and, for ``--layers`` recipes, the per-layer error. Choose on the
development world, then read the fold and the probe as the check. Usage:

    python scripts/int8_study.py --ckpt DIR/sim2real/model.ckpt --out int8_study.json \\
        --probe ../shared/real_places.csv

Recipes are ``name=key:value,...`` (keys: method, percentile, reduce_range, fp32, equalize, n); the
default list is :data:`RECIPES`.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from mpo_lightning.deploy.onnx import export
from mpo_lightning.deploy.quantize import (
    HeldOut,
    Recipe,
    agreement,
    cache_scans,
    layer_errors,
    probe_scans,
    quantize_int8,
)
from mpo_lightning.models.inference import load_model

RECIPES = [  # the softmax stays fp32 in all (quantize.Recipe)
    "all_int8=",  # the recipe export used before this study, less its uint8 softmax
    "percentile_99.99=percentile:99.99",
    "percentile_99.9999=percentile:99.9999",
    "minmax=method:minmax",
    "entropy=method:entropy",
    "reduce_range=reduce_range:1",
    "fp32_conv1=fp32:conv1",
    "fp32_classifier=fp32:classifier",
    "fp32_conv1_classifier=fp32:conv1+classifier",
    "fp32_conv1_conv2=fp32:conv1+conv2",
    "fp32_conv1_conv2_classifier=fp32:conv1+conv2+classifier",
    "minmax_fp32_conv1_classifier=method:minmax,fp32:conv1+classifier",
    "reduce_range_fp32_conv1_classifier=reduce_range:1,fp32:conv1+classifier",
    "calib_64=n:64",
    "calib_1024=n:1024",
]


def parse_recipe(text: str) -> tuple[str, Recipe, int]:
    name, _, spec = text.partition("=")
    kw, n = {}, 256
    for item in filter(None, spec.split(",")):
        key, _, value = item.partition(":")
        if key == "n":
            n = int(value)
        elif key == "fp32":
            kw["fp32_layers"] = tuple(value.split("+"))
        elif key == "reduce_range":
            kw["reduce_range"] = value in ("1", "true")
        elif key == "percentile":
            kw["percentile"] = float(value)
        elif key == "equalize":
            kw["equalize"] = float(value)
        elif key == "method":
            kw["method"] = value
        else:
            raise SystemExit(f"recipe {text!r}: unknown key {key!r}")
    return name, Recipe(**kw), n


def latency_ms(path: Path, x: np.ndarray, repeat: int = 5, number: int = 20) -> float:
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        for i in range(number):
            session.run(None, {"panorama": x[i % len(x):i % len(x) + 1]})
        best = min(best, (time.perf_counter() - t) / number)
    return best * 1e3


def datamodule(ckpt: str, sim_seed: int | None = None):
    """The checkpoint's data recipe (another simulator seed: ``sim_seed``), built where it is
    not yet in the cache folder, and set up on the CPU."""
    from mpo_lightning.data.datamodule import MPODataModule
    from mpo_lightning.models.checkpoints import read_checkpoint

    dmhp = dict(read_checkpoint(ckpt).get("datamodule_hyper_parameters") or {})
    dm = MPODataModule(**{**dmhp, **({} if sim_seed is None else {"sim_seed": sim_seed}),
                          "on_device": False})
    dm.prepare_data()
    dm.setup()
    return dm


def every_scan(dm) -> HeldOut:
    """Every scan of a world the model never trained on (a development world)."""
    xs, ys = zip(*(dm.tensors(s) for s in ("train", "val", "test")))
    x = np.concatenate([t.float().numpy() for t in xs])
    return HeldOut(x, np.concatenate([t.numpy() for t in ys]), [f"dev:{i}" for i in range(len(x))])


def summary(a: dict) -> dict:
    out = {k: a[k] for k in ("n", "same_category", "max_prob_diff", "mean_prob_diff")}
    out["changed"] = len(a["changed"])
    for k in ("fp32_accuracy", "int8_accuracy"):
        if k in a:
            out[k] = a[k]
    if "lost" in a:
        out["lost"] = a["lost"]
    return out


def study(ckpt: str, recipes: list[str], dev_seed: int, probe: str | None, layers: set[str]) -> dict:
    net, hp = load_model(ckpt)
    dm = datamodule(ckpt)
    dev = every_scan(datamodule(ckpt, dev_seed))
    probe_set = probe_scans(probe, hp) if probe else None
    result = {"ckpt": ckpt, "dev_sim_seed": dev_seed, "recipes": {}}
    with tempfile.TemporaryDirectory() as tmp:
        fp32 = Path(tmp) / "m.onnx"
        export(net, hp, fp32)
        result["fp32_latency_ms"] = latency_ms(fp32, dev.x[:20])
        for text in recipes:
            name, recipe, n = parse_recipe(text)
            calib, held, what = cache_scans(dm, n)
            int8 = Path(tmp) / f"{name}.onnx"
            t = time.perf_counter()
            reference = Path(tmp) / f"{name}.fp32.onnx"  # the graph int8 was made from
            quantize_int8(fp32, int8, calib, recipe=recipe, prepared=reference)
            row = {"recipe": recipe.describe(), "calib_n": n, "quantize_s": time.perf_counter() - t,
                   "dev": summary(agreement(fp32, int8, dev)),
                   "fold": summary(agreement(fp32, int8, held)),
                   "latency_ms": latency_ms(int8, dev.x[:20])}
            if probe_set is not None:
                row["probe"] = summary(agreement(fp32, int8, probe_set))
            if name in layers:
                row["layers"] = layer_errors(reference, int8, dev.x[::len(dev.x) // 64][:64])
            result["recipes"][name] = row
            d, f = row["dev"], row["fold"]
            print(f"{Path(ckpt).parent.parent.name}/{name:26s} dev {d['same_category']:.4f} "
                  f"({d['changed']} of {d['n']} changed, mean dp {d['mean_prob_diff']:.4f})  fold "
                  f"{f['same_category']:.4f} ({f['changed']})  probe "
                  f"{row.get('probe', {}).get('changed', '-')} changed "
                  f"{row.get('probe', {}).get('lost', '-')}  {row['latency_ms']:.2f} ms "
                  f"(fp32 {result['fp32_latency_ms']:.2f})", flush=True)
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", action="append", required=True)
    ap.add_argument("--recipes", nargs="*", default=RECIPES)
    ap.add_argument("--dev-sim-seed", type=int, default=1)
    ap.add_argument("--probe")
    ap.add_argument("--layers", nargs="*", default=["all_int8", "fp32_conv1_classifier"],
                    help="recipes whose per-layer error is measured")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    results = [study(c, args.recipes, args.dev_sim_seed, args.probe, set(args.layers))
               for c in args.ckpt]
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(json.dumps(results, indent=1))
    tmp.replace(args.out)


if __name__ == "__main__":
    main()
