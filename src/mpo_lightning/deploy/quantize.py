"""int8 for CPUs without fast bf16: an exported ONNX model quantized statically in ONNX Runtime
(QDQ, weights per channel, activations calibrated on training scans), and checked against its
fp32 export on held-out scans: the same category on at least ``AGREEMENT`` of them."""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..core.errors import ConfigError

log = logging.getLogger(__name__)
AGREEMENT = 0.99  # of the held-out scans on which int8 must pick fp32's category


class HeldOut(NamedTuple):
    """Scans the int8 model is checked on: panoramas, their labels where known (category
    indices; None: unlabelled) and what each scan is."""

    x: np.ndarray
    y: np.ndarray | None
    names: list[str]


def calibration_scans(ckpt: str | Path, hp: dict, calib: str | None, n: int, trust: bool = False,
                      world: bool = True) -> tuple[np.ndarray, HeldOut, str]:
    """(calibration panoramas, the held-out scans of the agreement check, what they are).
    ``calib``: a cache folder (its training split calibrates, its test split checks: the
    checkpoint's fold), scan files (a file, folder or glob; they calibrate, and the check runs
    on them), or None: the checkpoint's own training cache, where it is on this machine.
    ``world``: the fold's test scans are joined by the held-out world's (:func:`with_world`)."""
    if calib is None or (Path(calib) / "meta.json").is_file():
        dm = fold_data(ckpt, calib, trust)
        x, held, what = cache_scans(dm, n)
        if world:
            n_fold = len(held.names)
            held = with_world(held, hp, dm)
            what += f" and {len(held.names) - n_fold} scans of the held-out world"
        return x, held, what
    from ..data.inputs import expand_inputs, read_input

    files = expand_inputs(calib)
    files = [files[i] for i in np.linspace(0, len(files) - 1, min(n, len(files))).astype(int)]
    x = np.stack([read_input(f, hp).float().numpy() for f in files])
    what = f"{len(x)} scans of {calib}, checked on the same scans"
    return x, HeldOut(x, None, [str(f) for f in files]), what


def with_world(held: HeldOut, hp: dict, dm) -> HeldOut:
    """The fold's held-out scans joined by every scan of the held-out world (never trained on),
    at the checkpoint's own preset, at most ``quick`` (1,200 scans), simulated into its cache
    folder on first use. The fold's test scans alone are 180 for a small preset: a check of
    99 % on them allows one changed answer, and a near-tie more or less decides it."""
    from ..api.heldout import heldout_inputs, heldout_preset

    # beside the fold's own cache: the folder the checkpoint recorded may be another machine's
    x, y, names = heldout_inputs(hp, heldout_preset(dm.hparams.preset), 0, Path(dm.cache_path).parent,
                                 with_names=True)
    return HeldOut(np.concatenate([held.x, x.float().numpy()]), np.concatenate([held.y, y]),
                   held.names + names)


def probe_scans(labels: str | Path, hp: dict) -> HeldOut:
    """The labelled real scans of a labels CSV (``file,category[,sensor]``), read as predict
    reads them (each with its row's sensor, else the checkpoint's)."""
    from .. import CATEGORIES
    from ..data.inputs import read_input
    from ..data.labels import read_scan_labels
    from ..data.sensors import make_sensor

    rows = read_scan_labels(labels, "probe")
    x = np.stack([read_input(r.path, hp, make_sensor(r.sensor) if r.sensor else None).float().numpy()
                  for r in rows])
    return HeldOut(x, np.array([CATEGORIES.index(r.category) for r in rows]),
                   [str(r.shown) for r in rows])


def fold_data(ckpt: str | Path, cache: str | Path | None = None, trust: bool = False):
    """The checkpoint's fold of ``cache`` (default: its own training cache), set up: its
    DataModule as training built it, from the checkpoint's data hyper-parameters."""
    from ..data.datamodule import MPODataModule
    from ..models.checkpoints import read_checkpoint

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


@dataclass(frozen=True)
class Recipe:
    """How a model is quantized: the activations' calibration (``method``: percentile, minmax
    or entropy; ``percentile`` for the first), ``reduce_range`` (7-bit weights: on x86 CPUs
    without VNNI, ONNX Runtime's u8 x s8 kernel sums pairs of products in int16, which 8-bit
    weights can saturate) and ``fp32_layers``, layers left in fp32: ``conv<k>``, the k-th
    convolution (``conv1`` reads the panorama: uint8 would round a 0-1 depth to steps of
    1/255 of the sensor's range), and ``classifier``, the last linear layer (then the logits
    stay fp32 too). The softmax is never int8: uint8 probabilities would round the near-ties
    they exist to tell apart. ``equalize`` (alpha, 0-1): each channel between two convolutions
    rescaled before quantizing (:func:`equalize_channels`), None: not."""

    method: str = "percentile"
    percentile: float = 99.999
    reduce_range: bool = False
    fp32_layers: tuple[str, ...] = ()
    equalize: float | None = None

    def describe(self) -> str:
        calib = f"{self.method} {self.percentile:g}" if self.method == "percentile" else self.method
        return ", ".join([calib, "7-bit weights" if self.reduce_range else "8-bit weights",
                          f"fp32 {' + '.join(self.fp32_layers)}" if self.fp32_layers else
                          "every layer int8"]
                         + ([f"equalized (alpha {self.equalize:g})"] if self.equalize is not None else []))


# chosen on a development world (scripts/int8_study.py; the sim2real model of seed 0 on all 1,800
# scans of data.sim_seed=1): every layer int8 kept fp32's category on 98.8 %, conv1 in fp32 99.4,
# conv1 and the classifier 99.6 (conv2 as well: one scan more; 7-bit weights, minmax: no better)
DEFAULT_RECIPE = Recipe(fp32_layers=("conv1", "classifier"))


def fp32_nodes(model_path: Path, layers: tuple[str, ...]) -> list[str]:
    """The names of the nodes to leave in fp32 in an ONNX graph (nodes are in topological
    order): ``layers``' (:attr:`Recipe.fp32_layers`) and every node after the last linear
    layer (the softmax)."""
    import onnx

    nodes = onnx.load(str(model_path)).graph.node
    convs = [n.name for n in nodes if n.op_type == "Conv"]
    linear = [i for i, n in enumerate(nodes) if n.op_type in ("Gemm", "MatMul")]
    keep = [n.name for n in nodes[linear[-1] + 1:]] if linear else []
    for layer in layers:
        if layer == "classifier" and linear:
            keep.append(nodes[linear[-1]].name)
        elif layer.startswith("conv") and layer[4:].isdigit() and 1 <= int(layer[4:]) <= len(convs):
            keep.append(convs[int(layer[4:]) - 1])
        else:
            raise ConfigError(f"int8 fp32 layer {layer!r}: classifier or conv1..conv{len(convs)}")
    return keep


def equalize_channels(model_path: Path, out: Path, calib: np.ndarray, alpha: float = 0.5) -> int:
    """Per-channel equalization between convolutions (Nagel et al. 2019, SmoothQuant's
    balance): where a convolution's ReLU output (through max pools) feeds one convolution only,
    its channel ``i`` is divided by ``s_i = r_i**alpha / w_i**(1 - alpha)`` (``r_i``: the
    channel's largest activation on ``calib``; ``w_i``: the largest weight reading it) and the
    next convolution's weights on it are multiplied by ``s_i``. ReLU and max pooling commute
    with a positive scale, so the model computes the same function; its activations share one
    uint8 range per tensor with less waste. Written to ``out``; returns the pairs equalized."""
    import onnx
    import onnxruntime as ort
    from onnx import numpy_helper

    model = onnx.load(str(model_path))
    graph = model.graph
    weights = {t.name: t for t in graph.initializer}
    consumers: dict[str, list] = {}
    for node in graph.node:
        for name in node.input:
            consumers.setdefault(name, []).append(node)
    outputs = {o.name for o in graph.output}

    def plain_conv(node) -> bool:
        group = next((a.i for a in node.attribute if a.name == "group"), 1)
        return node.op_type == "Conv" and group == 1 and node.input[1] in weights

    def only_reader(tensor: str):
        readers = consumers.get(tensor, [])
        return readers[0] if len(readers) == 1 and tensor not in outputs else None

    pairs = []  # (conv, its ReLU's output, the conv it feeds)
    for node in graph.node:
        relu = only_reader(node.output[0]) if plain_conv(node) and len(node.input) > 2 else None
        if relu is None or relu.op_type != "Relu":
            continue
        tensor, nxt = relu.output[0], only_reader(relu.output[0])
        while nxt is not None and nxt.op_type == "MaxPool":
            tensor, nxt = nxt.output[0], only_reader(nxt.output[0])
        if nxt is not None and plain_conv(nxt) and nxt.input[0] == tensor:
            pairs.append((node, relu.output[0], nxt))
    if not pairs:
        onnx.save(model, str(out))
        return 0
    probe = onnx.ModelProto()
    probe.CopyFrom(model)
    probe.graph.output.extend(onnx.ValueInfoProto(name=r) for _, r, _ in pairs)
    session = ort.InferenceSession(probe.SerializeToString(), providers=["CPUExecutionProvider"])
    names = [r for _, r, _ in pairs]
    ranges = [0.0] * len(pairs)
    for i in range(0, len(calib), 32):
        got = session.run(names, {"panorama": calib[i:i + 32]})
        ranges = [np.maximum(r, g.max(axis=(0, 2, 3))) for r, g in zip(ranges, got)]
    arrays = {}

    def array(name):
        if name not in arrays:
            arrays[name] = numpy_helper.to_array(weights[name]).copy()
        return arrays[name]

    # last pair first: a convolution's weights are read (per input channel) after their rows
    # are rescaled by the pair after it, so each scale sees the weights it will multiply
    for (conv, _, nxt), r in reversed(list(zip(pairs, ranges))):
        w_next = array(nxt.input[1])
        w = np.abs(w_next).max(axis=(0, 2, 3))
        scale = np.where((r > 0) & (w > 0), r ** alpha / np.maximum(w, 1e-12) ** (1 - alpha), 1.0)
        scale = np.clip(scale, 1e-4, 1e4).astype(np.float32)
        array(conv.input[1])[...] /= scale[:, None, None, None]
        array(conv.input[2])[...] /= scale
        w_next *= scale[None, :, None, None]
    for name, value in arrays.items():
        weights[name].CopyFrom(numpy_helper.from_array(value, name))
    onnx.save(model, str(out))
    return len(pairs)


def _scans(x: np.ndarray, batch: int = 1):
    """``x`` as ONNX Runtime's calibration data reader, ``batch`` scans at a time."""
    from onnxruntime.quantization import CalibrationDataReader

    class Scans(CalibrationDataReader):
        def __init__(self):
            self.start = 0

        def get_next(self):
            if self.start >= len(x):
                return None
            self.start += batch
            return {"panorama": x[self.start - batch:self.start]}

    return Scans()


def quantize_int8(fp32: Path, out: Path, calib: np.ndarray, batch: int = 1,
                  recipe: Recipe = DEFAULT_RECIPE, prepared: Path | None = None) -> None:
    """``fp32`` (an exported model) as int8 at ``out``: QDQ, per-channel int8 weights,
    uint8 activations with ranges from ``calib``, fed one scan at a time (the percentile
    calibrator stacks every batch's activations, so batches must all be one size), as
    ``recipe`` says; ``prepared``: where to keep the fp32 graph it was made from (the same
    function, its tensors named as int8's: :func:`layer_errors`' reference)."""
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    methods = {"percentile": CalibrationMethod.Percentile, "minmax": CalibrationMethod.MinMax,
               "entropy": CalibrationMethod.Entropy}
    if recipe.method not in methods:
        raise ConfigError(f"int8 calibration {recipe.method!r}: one of {', '.join(methods)}")

    pre = out.with_name(out.name + ".pre")
    # shape inference and graph fusions first, as ONNX Runtime advises for static quantization
    try:
        quant_pre_process(str(fp32), str(pre))
        if recipe.equalize is not None:
            equalize_channels(pre, pre, calib, recipe.equalize)
        if prepared is not None:
            shutil.copyfile(pre, prepared)
        quantize_static(str(pre), str(out), _scans(calib, batch), quant_format=QuantFormat.QDQ,
                        per_channel=True, reduce_range=recipe.reduce_range,
                        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                        calibrate_method=methods[recipe.method],
                        nodes_to_exclude=fp32_nodes(pre, recipe.fp32_layers),
                        extra_options={"CalibPercentile": recipe.percentile})
    finally:
        pre.unlink(missing_ok=True)


def layer_errors(fp32: Path, int8: Path, x: np.ndarray) -> list[dict]:
    """Where int8 loses fp32's answers: for each quantized activation, in graph order, the
    signal-to-quantization-noise ratio (dB) of int8's value against fp32's on ``x``, the
    error carried from the input so far (a fall from one layer to the next: that layer).
    ``fp32``: the graph int8 was made from (``quantize_int8(prepared=)``; the exported model
    itself where the recipe does not equalize, which rescales the tensors between layers)."""
    import tempfile

    import onnx
    from onnxruntime.quantization.qdq_loss_debug import (
        collect_activations,
        compute_activation_error,
        create_activation_matching,
        modify_model_output_intermediate_tensors,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    with tempfile.TemporaryDirectory() as tmp:
        pre, pre_out, q_out = (Path(tmp) / n for n in ("pre.onnx", "pre_out.onnx", "q_out.onnx"))
        quant_pre_process(str(fp32), str(pre))  # the graph int8 was made from: the same names
        modify_model_output_intermediate_tensors(str(pre), str(pre_out))
        modify_model_output_intermediate_tensors(str(int8), str(q_out))
        errors = compute_activation_error(create_activation_matching(
            collect_activations(str(q_out), _scans(x)), collect_activations(str(pre_out), _scans(x))))
        order = [o for n in onnx.load(str(pre)).graph.node for o in n.output]
    return [{"tensor": t, "sqnr_db": float(errors[t]["xmodel_err"])}
            for t in order if "xmodel_err" in errors.get(t, {})]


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
    from .. import CATEGORIES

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
    world = np.array([n.startswith("heldout:") for n in held.names], bool)
    if world.any():  # the fold's scans and the held-out world's, each on its own
        out["parts"] = {name: {"n": int(part.sum()), "same_category": float((ca == cb)[part].mean())}
                        for name, part in (("fold", ~world), ("held-out world", world)) if part.any()}
    return out


def describe_changes(agree: dict, shown: int = 5) -> str:
    """``scan: fp32 coast 0.51 -> int8 urban 0.53 (true coast)``, for the first ``shown``."""
    parts = [f"{c['scan']}: fp32 {c['fp32']} {c['p_fp32']:.2f} -> int8 {c['int8']} {c['p_int8']:.2f}"
             + (f" (true {c['true']})" if "true" in c else "") for c in agree["changed"][:shown]]
    more = len(agree["changed"]) - shown
    return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")
