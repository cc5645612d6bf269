"""int8 for CPUs without fast bf16: an exported ONNX model quantized statically in ONNX Runtime
(QDQ, weights per channel, activations calibrated on training scans), and checked against its
fp32 export on held-out scans: the same category on at least ``AGREEMENT`` of them."""

from __future__ import annotations

import contextlib
import io
import logging
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .core.errors import ConfigError

log = logging.getLogger(__name__)
AGREEMENT = 0.99  # of the held-out scans on which int8 must pick fp32's category


class HeldOut(NamedTuple):
    """Scans the int8 model is checked on: panoramas, their labels where known (category
    indices; None: unlabelled) and what each scan is."""

    x: np.ndarray
    y: np.ndarray | None
    names: list[str]


def calibration_scans(ckpt: str | Path, hp: dict, calib: str | None, n: int, trust: bool = False
                      ) -> tuple[np.ndarray, HeldOut, str]:
    """(calibration panoramas, the held-out scans of the agreement check, what they are).
    ``calib``: a cache folder (its training split calibrates, its test split checks: the
    checkpoint's fold), scan files (a file, folder or glob; they calibrate, and the check runs
    on them), or None: the checkpoint's own training cache, where it is on this machine."""
    if calib is None or (Path(calib) / "meta.json").is_file():
        return cache_scans(fold_data(ckpt, calib, trust), n)
    from .data.inputs import expand_inputs, read_input

    files = expand_inputs(calib)
    files = [files[i] for i in np.linspace(0, len(files) - 1, min(n, len(files))).astype(int)]
    x = np.stack([read_input(f, hp).float().numpy() for f in files])
    what = f"{len(x)} scans of {calib}, checked on the same scans"
    return x, HeldOut(x, None, [str(f) for f in files]), what


def probe_scans(labels: str | Path, hp: dict) -> HeldOut:
    """The labelled real scans of a labels CSV (``file,category[,sensor]``), read as predict
    reads them (each with its row's sensor, else the checkpoint's)."""
    from . import CATEGORIES
    from .data.inputs import read_input
    from .data.labels import read_scan_labels
    from .data.sensors import make_sensor

    rows = read_scan_labels(labels)
    x = np.stack([read_input(r.path, hp, make_sensor(r.sensor) if r.sensor else None).float().numpy()
                  for r in rows])
    return HeldOut(x, np.array([CATEGORIES.index(r.category) for r in rows]),
                   [str(r.shown) for r in rows])


def fold_data(ckpt: str | Path, cache: str | Path | None = None, trust: bool = False):
    """The checkpoint's fold of ``cache`` (default: its own training cache), set up: its
    DataModule as training built it, from the checkpoint's data hyper-parameters."""
    from .data.datamodule import MPODataModule
    from .models.checkpoints import read_checkpoint

    dmhp = dict(read_checkpoint(ckpt, trust).get("datamodule_hyper_parameters") or {})
    if not dmhp:
        raise ConfigError(f"ckpt={ckpt}: records no training data; give calib=<scans>")
    dm = MPODataModule(**dmhp)
    dm.cache_path = Path(cache) if cache else dm._cache_path()
    if not (dm.cache_path / "meta.json").is_file():
        raise ConfigError(f"calib=: the checkpoint's training cache {dm.cache_path} is not on "
                          "this machine; give calib=<cache folder> or calib=<scan files>")
    dm.setup()
    return dm


def cache_scans(dm, n: int) -> tuple[np.ndarray, HeldOut, str]:
    """``n`` training scans of a set-up fold (a seeded draw) to calibrate on, its test scans
    (with their labels) to check on, and what they are."""
    train, test = (dm.tensors(s)[0].float().numpy() for s in ("train", "test"))
    pick = np.random.default_rng(0).permutation(len(train))[:n]
    held = HeldOut(test, dm.tensors("test")[1].numpy(), list(dm.sources["test"]))
    return train[np.sort(pick)], held, (f"{len(pick)} training scans of {dm.cache_path}, checked "
                                        f"on its {len(test)} test scans (fold {dm.hparams.fold})")


def quantize_int8(fp32: Path, out: Path, calib: np.ndarray, batch: int = 1) -> None:
    """``fp32`` (an exported model) as int8 at ``out``: QDQ, per-channel int8 weights,
    uint8 activations with ranges from ``calib``, fed one scan at a time (the percentile
    calibrator stacks every batch's activations, so batches must all be one size)."""
    from onnxruntime.quantization import (
        CalibrationDataReader,
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Batches(CalibrationDataReader):
        def __init__(self):
            self.start = 0

        def get_next(self):
            if self.start >= len(calib):
                return None
            self.start += batch
            return {"panorama": calib[self.start - batch:self.start]}

    pre = out.with_name(out.name + ".pre")
    # shape inference and graph fusions first, as ONNX Runtime advises for static quantization;
    # the calibration prints progress lines to stdout, kept out of export's own output
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            quant_pre_process(str(fp32), str(pre))
            # activation ranges at the 99.999th percentile: on the sim2real model, fp32's
            # category on 180 of 180 test scans (MinMax or entropy: 179; convolutions alone: 177)
            quantize_static(str(pre), str(out), Batches(), quant_format=QuantFormat.QDQ,
                            per_channel=True, activation_type=QuantType.QUInt8,
                            weight_type=QuantType.QInt8, calibrate_method=CalibrationMethod.Percentile,
                            extra_options={"CalibPercentile": 99.999})
    finally:
        pre.unlink(missing_ok=True)


def probabilities(path: Path, x: np.ndarray, batch: int = 64) -> np.ndarray:
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return np.concatenate([session.run(None, {"panorama": x[i:i + batch]})[0]
                           for i in range(0, len(x), batch)])


def agreement(fp32: Path, int8: Path, held: HeldOut | np.ndarray, batch: int = 64) -> dict:
    """How int8 compares with fp32 on the held-out scans: the share of the same category, the
    largest and mean difference of the probabilities, each scan whose category changed (fp32's
    and int8's answer with its probability), and, where the scans are labelled, both models'
    accuracy and the scans fp32 gets right and int8 does not (``lost``)."""
    from . import CATEGORIES

    if not isinstance(held, HeldOut):
        held = HeldOut(held, None, [str(i) for i in range(len(held))])
    a, b = probabilities(fp32, held.x, batch), probabilities(int8, held.x, batch)
    diff = np.abs(a - b)
    ca, cb = a.argmax(1), b.argmax(1)
    changed = [{"scan": held.names[i], "fp32": CATEGORIES[ca[i]], "p_fp32": float(a[i, ca[i]]),
                "int8": CATEGORIES[cb[i]], "p_int8": float(b[i, cb[i]]),
                **({"true": CATEGORIES[held.y[i]]} if held.y is not None else {})}
               for i in np.flatnonzero(ca != cb)]
    out = {"n": len(held.x), "same_category": float((ca == cb).mean()),
           "max_prob_diff": float(diff.max()), "mean_prob_diff": float(diff.mean()),
           "changed": changed}
    if held.y is not None:
        out.update(fp32_accuracy=float((ca == held.y).mean()), int8_accuracy=float((cb == held.y).mean()),
                   lost=[held.names[i] for i in np.flatnonzero((ca == held.y) & (cb != held.y))])
    return out


def describe_changes(agree: dict, shown: int = 5) -> str:
    """``scan: fp32 coast 0.51 -> int8 urban 0.53 (true coast)``, for the first ``shown``."""
    parts = [f"{c['scan']}: fp32 {c['fp32']} {c['p_fp32']:.2f} -> int8 {c['int8']} {c['p_int8']:.2f}"
             + (f" (true {c['true']})" if "true" in c else "") for c in agree["changed"][:shown]]
    more = len(agree["changed"]) - shown
    return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")
