"""The deployment benches: predict on one scan, a recording streamed end to end, ONNX Runtime
fp32 and int8, and a trained checkpoint every way it can be deployed."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..data.projection import to_panorama
from . import register
from .timing import best_of, best_of_interleaved, shared_dir


@register("predict", goals={
    "predict_latency_ms": ("<=", 25.0),
    "predict_latency_over_forward": ("<=", 1.5),
})
def bench_predict() -> dict:
    """One raw .pcd scan to a category on the CPU, read + project + forward at batch 1, through
    the functions that ``mpo_lightning.predict`` calls."""
    import tempfile

    from ..data.inputs import read_input
    from ..data.io import read_scan
    from ..data.synthetic.generate import write_pcd
    from ..data.synthetic.simulator import simulate_scan
    from ..models import create
    from ..models.inference import forward, inference_dtype, prepare_for_inference

    net = prepare_for_inference(create("vgg"), inference_dtype("auto"))
    hp = {"modality": "depth"}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scan.pcd"
        write_pcd(path, simulate_scan("urban", 0, 0))
        read = best_of(lambda: read_scan(path), 5, 10)
        x = read_input(path, hp)[None]
        # the two timed in alternating rounds, so that both see the machine as it is just then
        latency, fwd = best_of_interleaved(
            [lambda: int(forward(net, read_input(path, hp)[None]).argmax()), lambda: forward(net, x)],
            repeat=7, number=10)
    return {"predict_latency_ms": latency * 1e3, "predict_read_ms": read * 1e3,
            "predict_forward_ms": fwd * 1e3, "predict_latency_over_forward": latency / fwd,
            "predict_dtype": str(next(net.parameters()).dtype)}


def _drive(tmp: str, copies: int, shared: str | None = None) -> Path:
    """The bench's recording: the Velodyne pcap of ``../shared/real/`` played ``copies`` times
    (its packets repeated after one pcap header), five rotations a copy."""
    pcap = shared_dir(shared) / "real" / "hdl32e_road.pcap"
    if not pcap.is_file():
        raise FileNotFoundError(f"{pcap}: the real scans are not there (set MPO_SHARED_DIR)")
    drive = Path(tmp) / "drive.pcap"
    data = pcap.read_bytes()
    drive.write_bytes(data[:24] + data[24:] * copies)  # pcap: a 24-byte header, then packets
    return drive


def _stream(model: Path, drive: Path, tmp: str, precision: str = "auto") -> tuple[int, float]:
    """``predict`` over ``drive`` through ``model`` in this process, end to end (the model's
    loading included, and the CSV): rotations, and rotations per second of wall time."""
    from ..api import load_model
    from ..api.rows import write_rows

    start = time.perf_counter()
    rows = load_model(model, precision).predict_many(drive)
    write_rows(rows, Path(tmp) / "p.csv")
    return len(rows), len(rows) / (time.perf_counter() - start)


@register("stream", goals={
    "stream_scans_per_s": (">=", 100.0),
    "stream_int8_scans_per_s": (">=", 30.0),  # the deployment model on a CPU without fast bf16
})
def bench_stream(copies: int = 200, shared: str | None = None) -> dict:
    """``predict`` over a recording, end to end: one drive made of the Velodyne pcap of
    ``../shared/real/`` played ``copies`` times (200 copies: 1,000 rotations, 100 s of HDL-32E
    at 10 Hz) -> decode -> project -> batched forward of full-width ``vgg`` (an untrained
    checkpoint: ``only=deploy ckpt=`` streams a trained one) -> CSV and the timeline
    figure, rotations per second of wall time on this machine, the start (imports, model,
    figure: ~1.3 s here) included; then the same stream in fp32 (what a CPU without fast bf16
    runs) and through the int8 ONNX model that ``export quantize=int8`` writes."""
    import tempfile

    import torch

    from .. import CATEGORIES
    from ..models import create

    with tempfile.TemporaryDirectory() as tmp:
        drive = _drive(tmp, copies, shared)
        ckpt = Path(tmp) / "vgg.ckpt"
        net = create("vgg")
        torch.save({"hyper_parameters": {"model_name": "vgg", "class_names": list(CATEGORIES),
                                         "modality": "depth", "in_channels": 1, "model_kwargs": {}},
                    "state_dict": {f"net.{k}": v for k, v in net.state_dict().items()}}, ckpt)
        rotations, rate = _stream(ckpt, drive, tmp)
        # the deployment for a CPU without fast bf16: the same weights in fp32 (predict's
        # default there), and as export quantize=int8 writes them (ONNX Runtime)
        int8 = Path(tmp) / "vgg_int8.onnx"
        _int8_export(net, int8)
        walls = {name: _stream(model, drive, tmp, precision)[1]
                 for name, model, precision in (("fp32", ckpt, "32"), ("int8", int8, "auto"))}
    # the same forward passes alone, at predict's batch size, in this run: how fast the
    # machine was just now (these shared machines vary by tens of percent from hour to hour)
    from ..models.inference import forward, inference_dtype, prepare_for_inference

    fast, x = prepare_for_inference(net.eval(), inference_dtype("auto")), torch.rand(16, 1, 32, 384)
    forward(fast, x)
    t = time.perf_counter()
    for _ in range(20):
        forward(fast, x)
    forward_rate = 20 * len(x) / (time.perf_counter() - t)
    return {"stream_scans_per_s": rate, "stream_rotations": rotations,
            "stream_forward_only_scans_per_s": forward_rate,
            "stream_over_forward_only": rate / forward_rate,
            "stream_fp32_scans_per_s": walls["fp32"], "stream_int8_scans_per_s": walls["int8"],
            "stream_int8_over_fp32": walls["int8"] / walls["fp32"]}


def _int8_export(net, out: Path) -> None:
    """``net`` exported and quantized as ``export quantize=int8`` does, calibrated on
    simulated scans (timing only: no agreement check, the weights are untrained)."""
    import onnx

    from .. import CATEGORIES
    from ..data.synthetic.simulator import simulate_scan
    from ..deploy.onnx import export, metadata, set_metadata
    from ..deploy.quantize import quantize_int8

    hp = {"model_name": "vgg", "class_names": list(CATEGORIES), "modality": "depth"}
    fp32 = out.with_name("fp32_" + out.name)
    export(net, hp, fp32, check=False)
    calib = np.stack([to_panorama(simulate_scan(c, 0, i))[:1] for c in CATEGORIES for i in range(4)])
    quantize_int8(fp32, out, calib.astype(np.float32))
    proto = onnx.load(str(out))
    set_metadata(proto, {**metadata(hp), "precision": "int8", "calibration": "bench"})
    onnx.save(proto, str(out))


@register("onnx")
def bench_onnx() -> dict:
    """Full-width ``vgg`` at batch 1 in ONNX Runtime (fp32, the exported file, and int8 as
    ``export quantize=int8`` writes it) beside PyTorch (fp32, and the weights predict uses
    here), same untrained weights, one scan's panorama; and both ONNX models at batch 16."""
    import tempfile

    import onnxruntime as ort

    from .. import CATEGORIES
    from ..deploy.onnx import export
    from ..deploy.quantize import quantize_int8
    from ..models import create
    from ..models.inference import forward, inference_dtype, prepare_for_inference

    torch_net = create("vgg").eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "vgg.onnx"
        export(torch_net, {"model_name": "vgg", "class_names": list(CATEGORIES), "modality": "depth"},
               path, check=False)
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        x = np.random.default_rng(0).random((1, 1, 32, 384), np.float32)
        batch = np.random.default_rng(1).random((16, 1, 32, 384), np.float32)
        onnx_s = best_of(lambda: session.run(None, {"panorama": x}), 5, 20)
        onnx_batch_s = best_of(lambda: session.run(None, {"panorama": batch}), 3, 5)
        int8 = Path(tmp) / "vgg_int8.onnx"  # export quantize=int8's recipe, timing only
        quantize_int8(path, int8, np.random.default_rng(2).random((32, 1, 32, 384), np.float32))
        session8 = ort.InferenceSession(str(int8), providers=["CPUExecutionProvider"])
        int8_s = best_of(lambda: session8.run(None, {"panorama": x}), 5, 20)
        int8_batch_s = best_of(lambda: session8.run(None, {"panorama": batch}), 3, 5)
    import torch

    xt = torch.from_numpy(x)
    fp32_net = prepare_for_inference(torch_net)
    fast = prepare_for_inference(torch_net, inference_dtype("auto"))
    fp32_s = best_of(lambda: forward(fp32_net, xt), 5, 20)
    fast_s = best_of(lambda: forward(fast, xt), 5, 20)
    return {"onnx_latency_ms": onnx_s * 1e3, "torch_fp32_latency_ms": fp32_s * 1e3,
            "torch_predict_latency_ms": fast_s * 1e3, "onnx_over_torch_fp32": onnx_s / fp32_s,
            "onnx_int8_latency_ms": int8_s * 1e3, "onnx_int8_speedup": onnx_s / int8_s,
            "onnx_fp32_batch16_scans_per_s": 16 / onnx_batch_s,
            "onnx_int8_batch16_scans_per_s": 16 / int8_batch_s}


@register("deploy", goals={
    "deploy_int8_same_category": (">=", 0.99),
    "deploy_int8_accuracy_loss_points": ("<=", 1.0),
    "deploy_int8_probe_lost": ("<=", 0.0),  # real probe scans fp32 gets right and int8 not
    "deploy_onnx_int8_stream_scans_per_s": (">=", 30.0),  # 3x a 10 Hz sensor, end to end
    "deploy_int8_stream_over_onnx_fp32": (">", 1.0),  # int8 only where it is the faster
    # against the model it replaces (reference=: the full-width fp32 one)
    "deploy_int8_loss_vs_reference_points": ("<=", 1.0),
    "deploy_int8_probe_lost_vs_reference": ("<=", 0.0),
}, options=("ckpt", "reference"))
def bench_deploy(ckpt: str | None = None, reference: str | None = None, cache: str | None = None,
                 copies: int = 200, calib_n: int = 256, rounds: int = 5) -> dict:
    """A trained checkpoint (``ckpt=``) as each runtime would deploy it: PyTorch fp32 and
    predict's own weights (bf16 where fast), ONNX Runtime fp32 and int8 (``export
    quantize=int8``, calibrated on the checkpoint's training cache): latency at batch 1,
    scans/s at batch 16, accuracy on its fold's test split, int8's agreement with fp32, the
    real probe scans, and the int8 model streaming the bench's drive (``copies`` of the pcap)
    end to end. ``reference`` (``reference=``, a checkpoint of the same fold, the model to
    replace: the full-width one): its fp32 accuracy, probe and stream beside them, and what
    int8 loses against it. Needs the checkpoints' training cache on this machine (``cache``:
    another folder holding it); ``calib_n`` training scans calibrate the int8 model; each
    timing is the best of ``rounds``."""
    import tempfile

    import onnxruntime as ort
    import torch

    from ..core.errors import ConfigError
    from ..deploy.onnx import ExportError, export
    from ..deploy.quantize import agreement, cache_scans, fold_data, with_world
    from ..models.inference import forward, inference_dtype, load_model, prepare_for_inference, probabilities
    from ..sim2real import PRECISION as PROBE_PRECISION

    if not ckpt:
        print("deploy: skipped (give ckpt=<best.ckpt> of a trained model)")
        return {}
    net, hp = load_model(ckpt)
    dm = fold_data(ckpt, cache)
    if reference:  # before minutes of measuring: the two must be tested on the same scans
        ref_net, ref_hp = load_model(reference)
        if not np.array_equal(fold_data(reference, cache).tensors("test")[0].numpy(),
                              dm.tensors("test")[0].numpy()):
            raise ConfigError(f"reference={reference}: tested on other scans than ckpt={ckpt} "
                              "(another fold, preset or cache): give a checkpoint of the same fold")
    calib, held, _ = cache_scans(dm, calib_n)
    test, y = held.x, held.y
    one, sixteen = test[:1], test[:16]
    out = {"deploy_test_scans": float(len(test))}

    def torch_run(model, model_hp, dtype=torch.float32):
        prepared = prepare_for_inference(model, dtype)
        return lambda x: probabilities(forward(prepared, torch.from_numpy(x)), model_hp["model_name"]).numpy()

    def accuracy(run, x):
        probs = np.concatenate([run(x[i:i + 64]) for i in range(0, len(x), 64)])
        return float((probs.argmax(1) == y).mean() * 100)

    def measure(name, run):
        out[f"deploy_{name}_latency_ms"] = best_of(lambda: run(one), rounds, 20) * 1e3
        batch16 = best_of(lambda: run(sixteen), max(rounds // 2, 1), 5)
        out[f"deploy_{name}_batch16_scans_per_s"] = 16 / batch16
        out[f"deploy_{name}_test_accuracy"] = accuracy(run, test)

    for name, dtype in (("torch_fp32", torch.float32), ("torch_predict", inference_dtype("auto"))):
        measure(name, torch_run(net, hp, dtype))
    with tempfile.TemporaryDirectory() as tmp:
        fp32, int8 = Path(tmp) / "m.onnx", Path(tmp) / "m8.onnx"
        export(net, hp, fp32)
        checked = with_world(held, hp, dm)  # checked as export checks it
        try:
            export(net, hp, int8, int8=(calib, checked, "bench"))
        except ExportError as exc:  # a refused int8 model: a failed figure, the rest measured
            out["deploy_int8_refused"] = str(exc)
            int8 = None
        for name, path in (("onnx_fp32", fp32), ("onnx_int8", int8)):
            if path is not None:
                session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
                measure(name, lambda x, s=session: s.run(None, {"panorama": x})[0])
        drive = _drive(tmp, copies)
        out["deploy_onnx_fp32_stream_scans_per_s"] = _stream(fp32, drive, tmp)[1]
        if int8 is None:
            right = _probe_right({"fp32": (ckpt, PROBE_PRECISION)}, tmp)
        else:
            agree = agreement(fp32, int8, checked)
            right = _probe_right({"fp32": (ckpt, PROBE_PRECISION), "int8": (int8, "auto")}, tmp)
            out["deploy_onnx_int8_stream_scans_per_s"] = _stream(int8, drive, tmp)[1]
        if reference:
            out["deploy_reference_fp32_test_accuracy"] = accuracy(torch_run(ref_net, ref_hp), test)
            out["deploy_reference_fp32_stream_scans_per_s"] = _stream(reference, drive, tmp,
                                                                      PROBE_PRECISION)[1]
            right.update(_probe_right({"reference": (reference, PROBE_PRECISION)}, tmp))
    if int8 is None:
        if right:
            out["deploy_probe_scans"] = float(len(right["scans"]))
            out["deploy_probe_fp32_right"] = float(len(right["fp32"]))
        return out
    out["deploy_int8_same_category"] = agree["same_category"]  # the check's scans, as export's
    out["deploy_int8_same_category_fold"] = agree["parts"]["fold"]["same_category"]
    out["deploy_int8_checked_scans"] = float(agree["n"])
    out["deploy_int8_max_prob_diff"] = agree["max_prob_diff"]
    out["deploy_int8_accuracy_loss_points"] = (out["deploy_onnx_fp32_test_accuracy"]
                                               - out["deploy_onnx_int8_test_accuracy"])
    out["deploy_int8_speedup_vs_onnx_fp32"] = (out["deploy_onnx_fp32_latency_ms"]
                                               / out["deploy_onnx_int8_latency_ms"])
    out["deploy_int8_stream_over_onnx_fp32"] = (out["deploy_onnx_int8_stream_scans_per_s"]
                                                / out["deploy_onnx_fp32_stream_scans_per_s"])
    if right:
        out["deploy_probe_scans"] = float(len(right["scans"]))
        out["deploy_probe_fp32_right"] = float(len(right["fp32"]))
        out["deploy_probe_int8_right"] = float(len(right["int8"]))
        out["deploy_int8_probe_lost"] = float(len(right["fp32"] - right["int8"]))
    if reference:
        out["deploy_int8_loss_vs_reference_points"] = (out["deploy_reference_fp32_test_accuracy"]
                                                       - out["deploy_onnx_int8_test_accuracy"])
        out["deploy_int8_stream_over_reference"] = (out["deploy_onnx_int8_stream_scans_per_s"]
                                                    / out["deploy_reference_fp32_stream_scans_per_s"])
        if right:
            out["deploy_probe_reference_right"] = float(len(right["reference"]))
            out["deploy_int8_probe_lost_vs_reference"] = float(len(right["reference"] - right["int8"]))
    return out


def _probe_right(models: dict, tmp: str) -> dict:
    """The real probe scans (``../shared/real_places.csv``, or ``$MPO_SHARED_DIR``'s) through
    each of ``models`` (name: (checkpoint or ONNX file, predict's precision)): the files each
    gets right, and under ``scans`` every probe file; empty where the probe is not on this
    machine."""
    from ..api import load_model

    labels = shared_dir() / "real_places.csv"
    if not labels.is_file():
        print(f"deploy: no probe ({labels} is not there; set MPO_SHARED_DIR)")
        return {}
    right = {}
    for name, (model, precision) in models.items():
        rows = load_model(model, precision).predict_many(labels=labels)
        right[name] = {r["file"] for r in rows if r["correct"] == 1}
    right["scans"] = {r["file"] for r in rows}
    return right
