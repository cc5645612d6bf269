"""A trained model of the zoo, fusions included, as an ONNX model that outputs the six class
probabilities (what ``python -m mpo_lightning.export`` and :func:`mpo_lightning.export` write).

The input is ``panorama``: float32, N x C x 32 x 384 (dynamic N), the channels and their
scaling written into the model's metadata with the class names, the sensor and the intensity
scale it was trained with. On export the model is run in ONNX Runtime against PyTorch on the
real Sparse MPO panorama (where ``../shared/real`` or $MPO_SHARED_DIR/real has it) and on a
simulated scan of every category: the probabilities must agree within 1e-4, or nothing is
written. int8 (:mod:`.quantize`) is checked against the fp32 export on held-out scans.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..core.errors import ConfigError, MPOError

log = logging.getLogger(__name__)

TOLERANCE = 1e-4
REAL_PANORAMA = "sparse_mpo_depth_sample.npy"


class ExportError(MPOError):
    """The exported model does not give what PyTorch gives."""


class Probabilities(nn.Module):
    """The network with its output turned into class probabilities (softmax of logits, or exp
    of the fusions' log-probabilities)."""

    def __init__(self, net: nn.Module, log_probs: bool):
        super().__init__()
        self.net, self.log_probs = net, log_probs

    def forward(self, panorama: torch.Tensor) -> torch.Tensor:
        out = self.net(panorama)
        return out.exp() if self.log_probs else out.softmax(-1)


def metadata(hp: dict) -> dict[str, str]:
    """What a runtime needs to feed the model and read its output, as ONNX metadata."""
    from ..data.inputs import CHANNELS
    from ..data.sensors import make_sensor

    sensor = make_sensor(hp.get("input_sensor"))
    names = ["depth", "reflectance"]
    scale = {"depth": f"range / {sensor.max_range:g} m", "reflectance":
             f"intensity (0-255) / {sensor.max_intensity:g}"
             if hp.get("input_reflectance", "raw") == "raw" else
             "the intensity's rank among the scan's returns, in (0, 1)"}
    channels = [names[c] for c in CHANNELS[hp.get("modality") or "depth"]]
    return {"class_names": json.dumps(list(hp["class_names"])),
            "input_layout": json.dumps({"name": "panorama", "dtype": "float32",
                                        "shape": ["N", len(channels), sensor.height, sensor.width],
                                        "channels": channels,
                                        "scaling": {c: scale[c] for c in channels},
                                        "no_return": 0.0}),
            "output": "probabilities: N x 6, in class_names' order",
            "model_name": str(hp["model_name"]), "modality": str(hp.get("modality") or "depth"),
            "sensor": json.dumps(hp.get("input_sensor")),
            "intensity_scale": json.dumps(hp.get("input_intensity_scale", "auto")),
            "reflectance": str(hp.get("input_reflectance", "raw"))}


def check_inputs(hp: dict, real_dir: Path | None = None) -> tuple[torch.Tensor, list[str]]:
    """The panoramas the export is checked on: the real one where it is found, and one
    simulated scan of every category."""
    from .. import CATEGORIES
    from ..data.inputs import CHANNELS, model_input, read_as_panorama
    from ..data.projection import to_panorama
    from ..data.sensors import make_sensor
    from ..data.synthetic.simulator import simulate_scan

    sensor = make_sensor(hp.get("input_sensor"))
    xs, names = [], []
    if real_dir is None:
        beside = Path(__file__).resolve().parents[4] / "shared"
        real_dir = Path(os.environ.get("MPO_SHARED_DIR", beside)) / "real"
    real = Path(real_dir) / REAL_PANORAMA
    if real.is_file():
        pano, has_refl, _, _ = read_as_panorama(real, sensor, hp.get("input_intensity_scale", "auto"))
        if has_refl or 1 not in CHANNELS[hp.get("modality") or "depth"]:
            xs.append(model_input(pano, has_refl, hp, real))
            names.append(str(real))
        else:
            log.info("%s has no reflectance: the export is checked on simulated scans", real)
    for i, c in enumerate(CATEGORIES):
        xs.append(model_input(to_panorama(simulate_scan(c, i, 0, 7, sensor), sensor), True, hp, c))
        names.append(f"synthetic:{c}")
    return torch.stack(xs).float(), names


def export(net: nn.Module, hp: dict, out: Path, opset: int = 18, check: bool = True,
           real_dir: Path | None = None, int8: tuple | None = None, probe=None,
           recipe=None) -> dict:
    """Write ``net`` (a checkpoint's network, :func:`load_checkpoint_model`) to ``out``;
    returns what the check measured. ``int8``: (calibration panoramas, held-out scans, what
    they are) of :func:`mpo_lightning.deploy.quantize.calibration_scans`: the model is written
    quantized, once it agrees with its fp32 export on the held-out ones; ``probe``: labelled
    scans (:func:`~mpo_lightning.deploy.quantize.probe_scans`) whose answers are compared too;
    ``recipe``: how it is quantized (:class:`~mpo_lightning.deploy.quantize.Recipe`; default
    :data:`~mpo_lightning.deploy.quantize.DEFAULT_RECIPE`).
    ``check=False`` compares nothing (ONNX Runtime against PyTorch, int8 against fp32): the
    model is written with a warning, and its metadata says it was not checked."""
    import onnx

    from ..models.registry import model_spec

    model = Probabilities(net.eval().float(), model_spec(hp["model_name"]).log_probs).eval()
    x, names = check_inputs(hp, real_dir)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    qtmp = out.with_name(f".{out.name}.int8-{os.getpid()}")
    checked = {"checked": "true" if check else "false"}
    if not check:
        log.warning("%s: check=false: written without comparing ONNX Runtime with PyTorch%s",
                    out, " nor int8 with fp32" if int8 is not None else "")
    try:
        torch.onnx.export(model, (x[:2],), tmp, input_names=["panorama"],
                          output_names=["probabilities"], opset_version=opset, dynamo=True,
                          dynamic_shapes=({0: torch.export.Dim("batch")},), verbose=False,
                          external_data=False)  # one file to copy onto the robot
        proto = onnx.load(str(tmp))
        set_metadata(proto, {**metadata(hp), "precision": "fp32", **checked})
        onnx.save(proto, str(tmp))
        report = {"checked_on": names, "max_abs_diff": None}
        if check:
            report["max_abs_diff"] = diff = compare(model, tmp, x)
            if not diff <= TOLERANCE:
                raise ExportError(f"{out}: ONNX Runtime's probabilities differ from PyTorch's by "
                                  f"{diff:.2e} (> {TOLERANCE:g}) on {len(names)} scans; not written")
        if int8 is not None:
            from .quantize import DEFAULT_RECIPE, quantize_int8

            recipe = recipe or DEFAULT_RECIPE
            calib, held_out, what = int8
            quantize_int8(tmp, qtmp, calib, recipe=recipe)
            report["quantization"] = recipe.describe()
            if check:
                report["int8"] = check_int8(out, tmp, qtmp, held_out, what, probe)
            proto = onnx.load(str(qtmp))
            set_metadata(proto, {**metadata(hp), "precision": "int8", "calibration": what,
                                 "quantization": recipe.describe(), **checked})
            onnx.save(proto, str(qtmp))
            os.replace(qtmp, out)
        else:
            os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
        qtmp.unlink(missing_ok=True)
    report["ops"] = sorted({n.op_type for n in proto.graph.node})
    return report


def check_int8(out: Path, fp32: Path, int8: Path, held_out, what: str, probe=None) -> dict:
    """int8 against fp32 on the held-out scans (and the probe's): the report, or an
    :class:`ExportError` naming the scans whose category changed."""
    from .quantize import AGREEMENT, agreement, describe_changes

    agree = {**agreement(fp32, int8, held_out), "calibration": what}
    if probe is not None:
        agree["probe"] = agreement(fp32, int8, probe)
    if agree["same_category"] < AGREEMENT:
        accuracy = (f"; right on {agree['int8_accuracy']:.1%} of them, fp32 on "
                    f"{agree['fp32_accuracy']:.1%}" if "int8_accuracy" in agree else "")
        raise ExportError(f"{out}: int8 picks fp32's category on only {agree['same_category']:.1%} "
                          f"of {agree['n']} held-out scans (< {AGREEMENT:.0%}){accuracy}; changed: "
                          f"{describe_changes(agree)}; not written (check=false writes it "
                          "unchecked)")
    return agree


def set_metadata(proto, meta: dict[str, str]) -> None:
    """An ONNX model's metadata (what ``load_model`` and ``predict`` read back), replaced."""
    del proto.metadata_props[:]
    for key, value in meta.items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value


def compare(model: nn.Module, path: Path, x: torch.Tensor) -> float:
    """Largest difference of the probabilities, ONNX Runtime against PyTorch (fp32), at batch
    sizes 1 and all of ``x``."""
    import onnxruntime as ort

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    with torch.inference_mode():
        want = model(x).numpy()
    got = np.concatenate([session.run(None, {"panorama": x[:1].numpy()})[0],
                          session.run(None, {"panorama": x[1:].numpy()})[0]])
    return float(np.abs(got - want).max())


def export_checkpoint(ckpt: str | Path, out: str | Path, quantize: str = "none", check: bool = True,
                      probe: str | Path | None = None, calib: str | None = None, calib_n: int = 256,
                      opset: int = 18, trust: bool = False,
                      fp32_layers: tuple[str, ...] | None = None, check_world: bool = True) -> dict:
    """A checkpoint exported to ``out`` (.onnx), checked as :func:`export` checks it;
    ``quantize="int8"`` writes int8 calibrated on ``calib_n`` of the fold's training scans (or
    ``calib``'s) and compared with fp32 on its held-out scans and on ``probe``'s labelled
    scans, with ``fp32_layers`` left in fp32 (default: the recipe's,
    :data:`~mpo_lightning.deploy.quantize.DEFAULT_RECIPE`); ``check_world``: the held-out
    scans are the fold's test scans and the held-out world's
    (:func:`~mpo_lightning.deploy.quantize.with_world`). Returns :func:`export`'s report,
    with the model's hyper-parameters (``hp``)."""
    from ..models.inference import load_model

    if not str(out).endswith(".onnx"):
        raise ConfigError(f"out={out}: an .onnx file")
    if quantize not in ("none", "int8"):
        raise ConfigError(f"quantize={quantize}: none or int8")
    for key, value in (("probe", probe), ("fp32_layers", fp32_layers)):
        if value is not None and quantize != "int8":
            raise ConfigError(f"{key}=: for an int8 model; give quantize=int8")
    net, hp = load_model(ckpt, trust)
    int8 = probe_set = recipe = None
    if quantize == "int8":
        from dataclasses import replace

        from .quantize import DEFAULT_RECIPE, calibration_scans, probe_scans

        recipe = DEFAULT_RECIPE if fp32_layers is None else replace(DEFAULT_RECIPE,
                                                                     fp32_layers=tuple(fp32_layers))
        int8 = calibration_scans(str(ckpt), hp, calib, int(calib_n), trust, check and check_world)
        probe_set = probe_scans(probe, hp) if probe else None
    report = export(net, hp, Path(out), int(opset), check, int8=int8, probe=probe_set, recipe=recipe)
    return {**report, "hp": hp, "int8_written": int8 is not None}
