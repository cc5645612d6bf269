"""``python -m mpo_lightning.bench [--json FILE] [--only NAME ...]``: measured figures, each with
its goal, references timed side by side in the same process."""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

from .core.cli import run_tool
from .core.errors import MPOError
from .data.projection import HDL32E, Sensor, resize_bilinear, to_panorama

log = logging.getLogger(__name__)


def _best_of(fn, repeat: int = 5, number: int = 20) -> float:
    """Best mean seconds per call over ``repeat`` rounds of ``number`` calls."""
    return _best_of_interleaved([fn], repeat, number)[0]


def _best_of_interleaved(fns, repeat: int = 5, number: int = 20) -> list[float]:
    """:func:`_best_of` for several functions, their rounds taken in turn: a ratio of two
    is not skewed by the machine's speed drifting between them (these are shared)."""
    for fn in fns:
        fn()
    best = [math.inf] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            t = time.perf_counter()
            for _ in range(number):
                fn()
            best[i] = min(best[i], (time.perf_counter() - t) / number)
    return best


def project_loop(points: np.ndarray, sensor: Sensor = HDL32E, fast: bool = False) -> np.ndarray:
    """Reference: one point at a time in Python, as the textbook loop over the array's rows
    (``fast=True``: over ``tolist()`` with ``math``, the quickest pure-Python form)."""
    full = np.zeros((2, sensor.n_rings, sensor.n_columns), np.float32)
    spacing = (sensor.fov_up - sensor.fov_down) / (sensor.n_rings - 1)
    rows = points.tolist() if fast else points
    sqrt, asin, atan2, degrees = ((math.sqrt, math.asin, math.atan2, math.degrees) if fast else
                                  (np.sqrt, np.arcsin, np.arctan2, np.degrees))
    for x, y, z, i in rows:
        r = sqrt(x * x + y * y + z * z)
        if not sensor.min_range <= r < sensor.max_range:
            continue
        row = round(float((sensor.fov_up - degrees(asin(z / r))) / spacing))
        if not 0 <= row < sensor.n_rings:
            continue
        col = round(float((degrees(atan2(x, y)) - 180.0) * sensor.n_columns / 360.0)) % sensor.n_columns
        d = r / sensor.max_range
        if full[0, row, col] == 0 or d < full[0, row, col]:
            full[0, row, col] = d
            full[1, row, col] = min(i / sensor.max_intensity, 1.0)
    return resize_bilinear(full, sensor.height, sensor.width)


def project_argsort(points: np.ndarray, sensor: Sensor = HDL32E) -> np.ndarray:
    """Reference: the usual NumPy idiom (sort far-to-near, let the last write win)."""
    xyz, inten = points[:, :3], points[:, 3]
    r = np.linalg.norm(xyz, axis=1)
    keep = (r >= sensor.min_range) & (r < sensor.max_range)
    spacing = (sensor.fov_up - sensor.fov_down) / (sensor.n_rings - 1)
    row = np.rint((sensor.fov_up - np.degrees(np.arcsin(xyz[:, 2] / np.where(keep, r, 1)))) / spacing)
    col = np.rint((np.degrees(np.arctan2(xyz[:, 0], xyz[:, 1])) - 180) * sensor.n_columns / 360)
    keep &= (row >= 0) & (row < sensor.n_rings)
    row, col, r, inten = row[keep].astype(int), col[keep].astype(int) % sensor.n_columns, r[keep], inten[keep]
    order = np.argsort(-r, kind="stable")
    full = np.zeros((2, sensor.n_rings, sensor.n_columns), np.float32)
    full[0, row[order], col[order]] = r[order] / sensor.max_range
    full[1, row[order], col[order]] = np.clip(inten[order] / sensor.max_intensity, 0, 1)
    return resize_bilinear(full, sensor.height, sensor.width)


def bench_projection() -> dict:
    from .data.synthetic.simulator import simulate_scan

    pts = simulate_scan("urban", 0, 0)
    extra = simulate_scan("forest", 0, 0)  # pad to the 70k points of a full HDL-32E sweep
    pts = np.concatenate([pts, extra])[:70_000]
    fast = _best_of(lambda: to_panorama(pts), 7, 50)
    ref_sort = _best_of(lambda: project_argsort(pts), 3, 10)
    ref_loop = _best_of(lambda: project_loop(pts), 1, 1)
    ref_fast_loop = _best_of(lambda: project_loop(pts, fast=True), 1, 2)
    agree = float(np.abs(to_panorama(pts) - project_loop(pts, fast=True)).max())
    return {"projection_ms_per_scan": fast * 1e3, "projection_argsort_ms": ref_sort * 1e3,
            "projection_loop_ms": ref_loop * 1e3, "projection_speedup_vs_loop": ref_loop / fast,
            "projection_speedup_vs_argsort": ref_sort / fast,
            "projection_tolist_loop_ms": ref_fast_loop * 1e3,
            "projection_max_abs_diff_vs_loop": agree, "projection_points": len(pts)}


def bench_simulator() -> dict:
    from .data.synthetic.simulator import simulate_scan

    simulate_scan("residential", 0, 0)  # the area's mesh is built once per set
    n = 60
    t = time.perf_counter()
    for i in range(1, n + 1):
        to_panorama(simulate_scan("residential", 0, i))
    return {"simulator_scans_per_s": n / (time.perf_counter() - t)}


def bench_callbacks(n: int = 256) -> dict:
    """Extra test-time work of the default callbacks, full-width vgg, this machine."""
    import torch

    from .callbacks.rotation import shift_correct
    from .core.hardware import default_precision, use_channels_last
    from .models import create
    from .models.inference import prepare_for_inference
    from .viz.gradcam import gradcam

    net = create("vgg").eval()
    x = torch.rand(n, 1, 32, 384)
    if use_channels_last(net, "auto"):  # the layout the trained model has in the entry point
        net, x = net.to(memory_format=torch.channels_last), x.contiguous(memory_format=torch.channels_last)
    y = torch.randint(0, 6, (n,))
    t = time.perf_counter()
    for i in range(0, n, 64):
        gradcam(net, x[i:i + 64], y[i:i + 64])
    cam = time.perf_counter() - t
    bf16 = default_precision() == "bf16-mixed"
    fast = prepare_for_inference(net)  # as RotationRobustness sweeps
    xs = x.contiguous(memory_format=torch.channels_last)
    t = time.perf_counter()
    with torch.inference_mode(), torch.autocast("cpu", torch.bfloat16, enabled=bf16):
        for i in range(0, n, 256):  # RotationRobustness(step_deg=30): 12 distinct shifts
            shift_correct(fast, xs[i:i + 256], y[i:i + 256], list(range(0, 384, 32)))
    rot = time.perf_counter() - t
    return {"gradcam_s_per_1000_test_images": cam / n * 1000,
            "rotation_s_per_1000_test_images": rot / n * 1000}


def bench_figure_data(test_scans: int = 120, train_scans: int = 1080, epochs: int = 8) -> dict:
    """What a quick run writes at test for the paper's figures (the 96-angle rotation sweep of
    its test split, Grad-CAM's sums and the rotated fixed examples), as a share of the whole
    run (its training estimated from the bare loop's step time: 8 epochs of 1,080 scans at
    the quick profile's filters x 0.5), in this machine's precision: the full sweep (``vgg``)
    and the periodic one (``vgg_hcc_rwmp``: one 30 deg period computed)."""
    import math

    import torch

    from .callbacks.rotation import rotation_shifts, shift_correct
    from .core.hardware import default_precision
    from .models import create
    from .models.inference import prepare_for_inference
    from .models.timing import bare_loop_images_per_s
    from .viz.gradcam import class_maps, rotated_maps

    bf16 = default_precision() == "bf16-mixed"
    out = {}
    for name in ("vgg", "vgg_hcc_rwmp"):
        torch.manual_seed(0)
        net = create(name, width=0.5)
        x, y = torch.rand(test_scans, 1, 32, 384), torch.randint(0, 6, (test_scans,))
        rate = bare_loop_images_per_s(net, x[:64].clone(), y[:64].clone(), 64, 6, bf16)
        fit = epochs * math.ceil(train_scans / 64) * 64 / rate
        net.eval()
        fast = prepare_for_inference(net)
        _, shifts, _ = rotation_shifts(3.75, 384)
        xs = x.contiguous(memory_format=torch.channels_last)
        t = time.perf_counter()
        with torch.inference_mode(), torch.autocast("cpu", torch.bfloat16, enabled=bf16):
            shift_correct(fast, xs, y, shifts.tolist())
        rotation = time.perf_counter() - t
        t = time.perf_counter()
        class_maps(net, [(x, y)], 6, size=None)
        rotated_maps(net, x[:6])
        cam = time.perf_counter() - t
        out[f"figure_data_{name}_s"] = rotation + cam
        out[f"figure_data_{name}_rotation_s"] = rotation
        out[f"figure_data_share_{name}"] = (rotation + cam) / (fit + rotation + cam)
    return out


def bench_fusion_sweep(scans: int = 32) -> dict:
    """A member fusion's 96-angle sweep (softmax average of ``vgg`` and ``vgg_hcc_rwmp``, the
    quick profile's width, this machine's precision): each member shifted its own way (the
    HCC member's trunk 8 times, the other's 96) against the input rolled through the whole
    fusion at every angle, on the same scans; the counts must be the same."""
    import torch

    from .callbacks.rotation import rotation_shifts, shift_correct
    from .core.hardware import default_precision
    from .models import SoftmaxAverage, create
    from .models.inference import prepare_for_inference

    torch.manual_seed(0)
    fused = SoftmaxAverage(create("vgg", width=0.5).eval(), create("vgg_hcc_rwmp", width=0.5).eval())
    fast = prepare_for_inference(fused)
    x = torch.rand(scans, 2, 32, 384).contiguous(memory_format=torch.channels_last)
    y = torch.randint(0, 6, (scans,))
    shifts = rotation_shifts(3.75, 384)[1].tolist()
    with torch.inference_mode(), torch.autocast("cpu", torch.bfloat16,
                                                enabled=default_precision() == "bf16-mixed"):
        t = time.perf_counter()
        swept = shift_correct(fast, x, y, shifts)
        members = time.perf_counter() - t
        t = time.perf_counter()
        full = torch.stack([(fast(torch.roll(x, s, -1)).argmax(1) == y).sum() for s in shifts])
        whole = time.perf_counter() - t
    if not torch.equal(swept, full.to(swept)):
        raise RuntimeError("the member fusion's sweep differs from the full sweep")
    return {"fusion_sweep_s_per_1000_test_images": members / scans * 1000,
            "fusion_sweep_over_full_sweep": members / whole}


def bench_gist(sizes: tuple[int, ...] = (64, 1024)) -> dict:
    """GIST's peak memory (tracemalloc, which sees NumPy's buffers) for two numbers of images:
    in chunks it does not grow with the dataset (all at once it took ~7 MB per scan)."""
    import tracemalloc

    from .paper.baselines import gist_features

    rng = np.random.default_rng(0)
    out = {}
    for n in sizes:
        images = rng.random((n, 32, 384), dtype=np.float32)
        gist_features(images[:2])  # the filter bank is built once per process
        tracemalloc.start()
        t = time.perf_counter()
        gist_features(images)
        seconds = time.perf_counter() - t
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        out[f"gist_peak_mb_{n}_images"] = peak / 2**20
        out["gist_s_per_1000_images"] = seconds / n * 1000
    first, last = (out[f"gist_peak_mb_{n}_images"] for n in (sizes[0], sizes[-1]))
    out["gist_peak_growth_ratio"] = last / first
    return out


def bench_training(width: float | None = None, steps: int = 40, batch: int = 64) -> dict:
    """Lightning fit on the DataModule (on-device augmentation included) against a bare loop,
    same model, batch, data and device (the GPU when there is one: full-width vgg there,
    width 0.5 on a CPU), in the same process; and bf16 against fp32 on a CPU that does bf16 fast."""
    import lightning as L
    import torch

    from .core.hardware import cpu_has_fast_bf16, default_precision, use_channels_last
    from .models import create
    from .models.module import PlaceClassifier
    from .models.timing import bare_loop_images_per_s, sync
    from .runs.config import compose_train, datamodule

    device = "cuda" if torch.cuda.is_available() else "cpu"
    width = width or (1.0 if device == "cuda" else 0.5)
    steps = steps * 5 if device == "cuda" else steps
    dm = datamodule(compose_train(["data.preset=quick", f"data.batch_size={batch}"]))
    dm.prepare_data()
    dm.setup("fit")
    x, y = dm.tensors("train")
    precision = default_precision()
    bf16 = precision == "bf16-mixed"

    class Clock(L.Callback):
        def on_train_batch_start(self, trainer, *a):
            if trainer.global_step == 3:  # after warm-up
                sync(device)
                self.t, self.start = time.perf_counter(), trainer.global_step

        def on_train_end(self, trainer, *a):
            sync(device)
            self.rate = (trainer.global_step - self.start) * batch / (time.perf_counter() - self.t)

    # Each side is measured after the other has warmed the kernel caches (oneDNN, cuDNN), and
    # the bare loop twice (before and after), keeping its best: the order flatters no one.
    torch.manual_seed(0)
    bare_first = bare_loop_images_per_s(create("vgg", width=width), x, y, batch, steps // 2, bf16,
                                         device)
    clock = Clock()
    trainer = L.Trainer(accelerator=device, devices=1, max_steps=steps + 3, precision=precision,
                        logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, limit_val_batches=0, callbacks=[clock],
                        num_sanity_val_steps=0)
    net = create("vgg", width=width)
    if use_channels_last(net, "auto"):  # as the entry point does
        net = net.to(memory_format=torch.channels_last)
        dm.channels_last = True
    trainer.fit(PlaceClassifier(net), datamodule=dm)
    fit_data_device = str(dm.tensors("train")[0].device)  # setup moved the fold to the trainer's
    torch.manual_seed(0)
    bare = max(bare_first, bare_loop_images_per_s(create("vgg", width=width), x, y, batch, steps,
                                                   bf16, device))
    x, y = x.cpu(), y.cpu()
    full_fp32 = bare_loop_images_per_s(create("vgg"), x, y, batch, 8, False)
    cpu = {"vgg_train_images_per_s_fp32": full_fp32, "cpu_has_fast_bf16": str(cpu_has_fast_bf16())}
    if cpu_has_fast_bf16():  # elsewhere bf16 is emulated, slow, and never the default: not timed
        full_bf16 = bare_loop_images_per_s(create("vgg"), x, y, batch, 8, True)
        cpu.update(vgg_train_images_per_s_bf16=full_bf16, bf16_speedup=full_bf16 / full_fp32)
    return {"train_device": torch.cuda.get_device_name() if device == "cuda" else "cpu",
            "train_precision": precision, "train_images_per_s_lightning": clock.rate,
            "train_images_per_s_bare_loop": bare, "train_overhead_ratio": clock.rate / bare,
            "train_bench_width": width, "train_data_device_lightning": fit_data_device,
            "train_data_device_bare_loop": device, **cpu}


def bench_channels_last(steps: int = 6, batch: int = 64) -> dict:
    """Training images/s with channels_last over the default layout, per model and width, in
    the CPU's training precision (what ``perf.channels_last: auto`` is based on)."""
    import torch

    from .core.hardware import default_precision
    from .models import create
    from .models.timing import bare_loop_images_per_s

    bf16 = default_precision() == "bf16-mixed"
    gen = torch.Generator().manual_seed(0)
    x, y = torch.rand(256, 1, 32, 384, generator=gen), torch.randint(0, 6, (256,), generator=gen)
    out = {}
    for name, width in (("vgg", 1.0), ("vgg", 0.5), ("vgg", 0.25), ("vgg", 0.125), ("resnet20", 1.0)):
        rate = {}
        for layout in (False, True):
            torch.manual_seed(0)
            rate[layout] = bare_loop_images_per_s(create(name, width=width), x, y, batch, steps,
                                                   bf16, channels_last=layout)
        out[f"channels_last_speedup_{name}_w{width:g}"] = rate[True] / rate[False]
    return out


def bench_cache() -> dict:
    from .data.cache import load_cache
    from .runs.config import compose_train, datamodule

    dm = datamodule(compose_train(["data.preset=quick"]))  # the cache training uses
    dm.prepare_data()
    path = dm.cache_path
    n = len(load_cache(path).source)
    size = (path / "panoramas.npy").stat().st_size
    load_cache(path)  # warm the page cache: the figure is the loader's, not the disk's
    t = _best_of(lambda: np.ascontiguousarray(load_cache(path).panoramas), 3, 3)
    return {"cache_bytes_per_scan": size / n, "cache_load_scans_per_s": n / t, "cache_scans": n}


FULL_MPO_SCANS = 34_200  # the Sparse MPO


def bench_checksum() -> dict:
    """What checking a cache's BLAKE2b costs, on the ``small`` cache, beside loading it, and
    projected on a full-size cache (34,200 scans) at the same rates."""
    from .data.cache import content_checksum, load_cache
    from .runs.config import compose_train, datamodule

    dm = datamodule(compose_train(["data.preset=small"]))
    dm.prepare_data()
    file = dm.cache_path / "panoramas.npy"
    size, n = file.stat().st_size, len(load_cache(dm.cache_path).source)
    content_checksum(file)  # warm the page cache: the figure is the hash's, not the disk's
    check = _best_of(lambda: content_checksum(file), 3, 1)
    load = _best_of(lambda: np.ascontiguousarray(np.load(file)), 3, 1)
    full = FULL_MPO_SCANS * size / n
    return {"checksum_small_s": check, "checksum_gb_per_s": size / check / 1e9,
            "checksum_over_load": check / load, "checksum_full_projected_s": check * full / size,
            "load_full_projected_s": load * full / size}


def _shared_dir(shared: str | None = None) -> Path:
    """The shared real data: ``shared``, else ``$MPO_SHARED_DIR``, else ``../shared`` beside
    the checkout."""
    import os

    return Path(shared or os.environ.get("MPO_SHARED_DIR", Path(__file__).resolve().parents[3] / "shared"))


def bench_readers(shared: str | None = None) -> dict:
    """Real LiDAR in, one thread: ms per nuScenes ``.pcd.bin`` read, rotations per second
    from the Velodyne pcap, and scans per second from a ROS 1 bag written from its rotations
    (``../shared/real/``, or $MPO_SHARED_DIR/real)."""
    import tempfile

    from .data.io import load_scan
    from .data.recordings import read_sequence, write_bag

    real = _shared_dir(shared) / "real"
    nuscenes, pcap = real / "nuscenes_n015_lidar_top.pcd.bin", real / "hdl32e_road.pcap"
    if not (nuscenes.is_file() and pcap.is_file()):
        raise FileNotFoundError(f"{real}: the real scans are not there (set MPO_SHARED_DIR)")
    out = {"nuscenes_read_ms": 1000 * _best_of(lambda: load_scan(nuscenes), 5, 50)}
    recording = read_sequence(pcap)
    rotations = list(recording)
    out["pcap_rotations_per_s"] = len(rotations) / _best_of(lambda: list(recording), 3, 5)
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_bag(Path(tmp) / "drive.bag", rotations * 8)
        from_bag = read_sequence(bag)
        out["bag_scans_per_s"] = len(rotations) * 8 / _best_of(lambda: list(from_bag), 3, 2)
    return out


def bench_predict() -> dict:
    """One raw .pcd scan to a category on the CPU, read + project + forward at batch 1, through
    the functions that ``mpo_lightning.predict`` calls."""
    import tempfile

    from .data.inputs import read_input
    from .data.io import read_scan
    from .data.synthetic.generate import write_pcd
    from .data.synthetic.simulator import simulate_scan
    from .models import create
    from .models.inference import forward, inference_dtype, prepare_for_inference

    net = prepare_for_inference(create("vgg"), inference_dtype("auto"))
    hp = {"modality": "depth"}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scan.pcd"
        write_pcd(path, simulate_scan("urban", 0, 0))
        read = _best_of(lambda: read_scan(path), 5, 10)
        x = read_input(path, hp)[None]
        # the two timed in alternating rounds, so that both see the machine as it is just then
        latency, fwd = _best_of_interleaved(
            [lambda: int(forward(net, read_input(path, hp)[None]).argmax()), lambda: forward(net, x)],
            repeat=7, number=10)
    return {"predict_latency_ms": latency * 1e3, "predict_read_ms": read * 1e3,
            "predict_forward_ms": fwd * 1e3, "predict_latency_over_forward": latency / fwd,
            "predict_dtype": str(next(net.parameters()).dtype)}


def _drive(tmp: str, copies: int, shared: str | None = None) -> Path:
    """The bench's recording: the Velodyne pcap of ``../shared/real/`` played ``copies`` times
    (its packets repeated after one pcap header), five rotations a copy."""
    pcap = _shared_dir(shared) / "real" / "hdl32e_road.pcap"
    if not pcap.is_file():
        raise FileNotFoundError(f"{pcap}: the real scans are not there (set MPO_SHARED_DIR)")
    drive = Path(tmp) / "drive.pcap"
    data = pcap.read_bytes()
    drive.write_bytes(data[:24] + data[24:] * copies)  # pcap: a 24-byte header, then packets
    return drive


def _stream(model: Path, drive: Path, tmp: str, precision: str = "auto") -> tuple[int, float]:
    """``predict`` over ``drive`` through ``model`` in this process, end to end (the model's
    loading included, and the CSV): rotations, and rotations per second of wall time."""
    from .api import load_model
    from .api.rows import write_rows

    start = time.perf_counter()
    rows = load_model(model, precision).predict_many(drive)
    write_rows(rows, Path(tmp) / "p.csv")
    return len(rows), len(rows) / (time.perf_counter() - start)


def bench_stream(copies: int = 200, shared: str | None = None) -> dict:
    """``predict`` over a recording, end to end: one drive made of the Velodyne pcap of
    ``../shared/real/`` played ``copies`` times (200 copies: 1,000 rotations, 100 s of HDL-32E
    at 10 Hz) -> decode -> project -> batched forward of full-width ``vgg`` (an untrained
    checkpoint: ``--only deploy --ckpt`` streams a trained one) -> CSV and the timeline
    figure, rotations per second of wall time on this machine, the start (imports, model,
    figure: ~1.3 s here) included; then the same stream in fp32 (what a CPU without fast bf16
    runs) and through the int8 ONNX model that ``export quantize=int8`` writes."""
    import tempfile

    import torch

    from . import CATEGORIES
    from .models import create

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
    from .models.inference import forward, inference_dtype, prepare_for_inference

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

    from . import CATEGORIES
    from .data.synthetic.simulator import simulate_scan
    from .deploy.onnx import export, metadata, set_metadata
    from .deploy.quantize import quantize_int8

    hp = {"model_name": "vgg", "class_names": list(CATEGORIES), "modality": "depth"}
    fp32 = out.with_name("fp32_" + out.name)
    export(net, hp, fp32, check=False)
    calib = np.stack([to_panorama(simulate_scan(c, 0, i))[:1] for c in CATEGORIES for i in range(4)])
    quantize_int8(fp32, out, calib.astype(np.float32))
    proto = onnx.load(str(out))
    set_metadata(proto, {**metadata(hp), "precision": "int8", "calibration": "bench"})
    onnx.save(proto, str(out))


def bench_onnx() -> dict:
    """Full-width ``vgg`` at batch 1 in ONNX Runtime (fp32, the exported file, and int8 as
    ``export quantize=int8`` writes it) beside PyTorch (fp32, and the weights predict uses
    here), same untrained weights, one scan's panorama; and both ONNX models at batch 16."""
    import tempfile

    import onnxruntime as ort

    from . import CATEGORIES
    from .deploy.onnx import export
    from .deploy.quantize import quantize_int8
    from .models import create
    from .models.inference import forward, inference_dtype, prepare_for_inference

    torch_net = create("vgg").eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "vgg.onnx"
        export(torch_net, {"model_name": "vgg", "class_names": list(CATEGORIES), "modality": "depth"},
               path, check=False)
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        x = np.random.default_rng(0).random((1, 1, 32, 384), np.float32)
        batch = np.random.default_rng(1).random((16, 1, 32, 384), np.float32)
        onnx_s = _best_of(lambda: session.run(None, {"panorama": x}), 5, 20)
        onnx_batch_s = _best_of(lambda: session.run(None, {"panorama": batch}), 3, 5)
        int8 = Path(tmp) / "vgg_int8.onnx"  # export quantize=int8's recipe, timing only
        quantize_int8(path, int8, np.random.default_rng(2).random((32, 1, 32, 384), np.float32))
        session8 = ort.InferenceSession(str(int8), providers=["CPUExecutionProvider"])
        int8_s = _best_of(lambda: session8.run(None, {"panorama": x}), 5, 20)
        int8_batch_s = _best_of(lambda: session8.run(None, {"panorama": batch}), 3, 5)
    import torch

    xt = torch.from_numpy(x)
    fp32_net = prepare_for_inference(torch_net)
    fast = prepare_for_inference(torch_net, inference_dtype("auto"))
    fp32_s = _best_of(lambda: forward(fp32_net, xt), 5, 20)
    fast_s = _best_of(lambda: forward(fast, xt), 5, 20)
    return {"onnx_latency_ms": onnx_s * 1e3, "torch_fp32_latency_ms": fp32_s * 1e3,
            "torch_predict_latency_ms": fast_s * 1e3, "onnx_over_torch_fp32": onnx_s / fp32_s,
            "onnx_int8_latency_ms": int8_s * 1e3, "onnx_int8_speedup": onnx_s / int8_s,
            "onnx_fp32_batch16_scans_per_s": 16 / onnx_batch_s,
            "onnx_int8_batch16_scans_per_s": 16 / int8_batch_s}


def bench_precision(ckpt: str | None = None, per_category: int = 15) -> dict:
    """``predict``'s bf16 weights against fp32 on a trained checkpoint (``--ckpt``): the same
    category, and how far the probabilities move, on ``per_category`` simulated scans of each
    category from set 0 (fold 0's test set)."""
    import torch

    from .data.synthetic.simulator import simulate_scan
    from .models.inference import forward, load_model, prepare_for_inference, probabilities

    if not ckpt:
        print("precision: skipped (give --ckpt <best.ckpt> of a trained model)")
        return {}
    net, hp = load_model(ckpt)
    channels = [0, 1] if hp["modality"] == "both" else [1] if hp["modality"] == "reflectance" else [0]
    x = torch.from_numpy(np.stack([to_panorama(simulate_scan(c, 0, i))[channels]
                                   for c in hp["class_names"] for i in range(per_category)]))
    probs = {}
    for dtype in (torch.float32, torch.bfloat16):
        out = forward(prepare_for_inference(net, dtype), x)
        probs[dtype] = probabilities(out, hp["model_name"])
    same = (probs[torch.float32].argmax(1) == probs[torch.bfloat16].argmax(1)).sum()
    return {"precision_scans": len(x), "precision_same_category": int(same),
            "precision_max_prob_diff": float((probs[torch.float32] - probs[torch.bfloat16]).abs().max())}


def _gemm_per_s(dtype, n: int = 2048) -> float:
    """This machine's own GEMM rate (multiply-adds x 2 per second) at ``dtype``, all threads:
    the peak that the model's figures are a fraction of."""
    import torch

    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    return 2 * n ** 3 / _best_of(lambda: torch.mm(a, b), 3, 5)


def _int8_gemm_per_s(n: int = 1024) -> float:
    """The int8 GEMM rate of ONNX Runtime's own kernel (MatMulInteger, u8 x s8: what an
    ``export quantize=int8`` model runs on). Not torch's ``_int_mm``: on a CPU without VNNI it
    falls back to a reference loop (0.7 GFLOP/s on an AVX-512 Xeon, 8 minutes a measure) that
    no deployment uses."""
    import numpy as np
    import onnxruntime as ort
    from onnx import TensorProto, helper

    rng = np.random.default_rng(0)
    b = rng.integers(-128, 128, (n, n), dtype=np.int8)
    graph = helper.make_graph(
        [helper.make_node("MatMulInteger", ["a", "b"], ["y"])], "int8_gemm",
        [helper.make_tensor_value_info("a", TensorProto.UINT8, [n, n])],
        [helper.make_tensor_value_info("y", TensorProto.INT32, [n, n])],
        [helper.make_tensor("b", TensorProto.INT8, [n, n], b.tobytes(), raw=True)])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    a = rng.integers(0, 256, (n, n), dtype=np.uint8)
    return 2 * n ** 3 / _best_of(lambda: session.run(None, {"a": a}), 3, 5)


def bench_peak(batch: int = 64) -> dict:
    """Full-width ``vgg`` as a fraction of this machine's own GEMM peak: GFLOP per image from
    torch's FlopCounter (forward; forward + backward for a training step) x images/s ÷ the
    fp32 (and bf16, int8 where fast) GEMM rate measured here. The "close to the limit" figures
    of a CPU without fast bf16 hold, or not, on any machine."""
    import torch
    import torch.nn.functional as F
    from torch.utils.flop_counter import FlopCounterMode

    from .core.hardware import cpu_has_fast_bf16
    from .models import create
    from .models.inference import forward, prepare_for_inference
    from .models.timing import bare_loop_images_per_s

    net = create("vgg")
    x1 = torch.zeros(1, 1, 32, 384)
    with FlopCounterMode(display=False) as fwd:
        net.eval()(x1)
    net.train()
    with FlopCounterMode(display=False) as train:
        F.cross_entropy(net(torch.zeros(2, 1, 32, 384)), torch.zeros(2, dtype=torch.long)).backward()
    gflop_fwd, gflop_train = fwd.get_total_flops() / 1e9, train.get_total_flops() / 2e9
    peak = {"fp32": _gemm_per_s(torch.float32) / 1e9}
    if cpu_has_fast_bf16():
        peak["bf16"] = _gemm_per_s(torch.bfloat16) / 1e9
    peak["int8_onnxruntime"] = _int8_gemm_per_s() / 1e9
    prepared = prepare_for_inference(net)
    b16 = torch.rand(16, 1, 32, 384)
    infer1 = 1 / _best_of(lambda: forward(prepared, x1), 5, 20)
    infer16 = 16 / _best_of(lambda: forward(prepared, b16), 3, 5)
    data = torch.rand(512, 1, 32, 384)
    labels = torch.randint(0, 6, (512,))
    train_rate = bare_loop_images_per_s(create("vgg"), data, labels, batch, 8, False)
    out = {"vgg_gflop_per_image_forward": gflop_fwd, "vgg_gflop_per_image_train_step": gflop_train,
           **{f"gemm_peak_gflop_per_s_{k}": v for k, v in peak.items()},
           "vgg_fp32_inference_b1_share_of_peak": gflop_fwd * infer1 / peak["fp32"],
           "vgg_fp32_inference_b16_share_of_peak": gflop_fwd * infer16 / peak["fp32"],
           "vgg_fp32_train_share_of_peak": gflop_train * train_rate / peak["fp32"],
           "vgg_fp32_inference_ceiling_scans_per_s": peak["fp32"] / gflop_fwd}
    return out


def bench_deploy(ckpt: str | None = None, reference: str | None = None, cache: str | None = None,
                 copies: int = 200, calib_n: int = 256, rounds: int = 5) -> dict:
    """A trained checkpoint (``--ckpt``) as each runtime would deploy it: PyTorch fp32 and
    predict's own weights (bf16 where fast), ONNX Runtime fp32 and int8 (``export
    quantize=int8``, calibrated on the checkpoint's training cache): latency at batch 1,
    scans/s at batch 16, accuracy on its fold's test split, int8's agreement with fp32, the
    real probe scans, and the int8 model streaming the bench's drive (``copies`` of the pcap)
    end to end. ``reference`` (``--reference``, a checkpoint of the same fold, the model to
    replace: the full-width one): its fp32 accuracy, probe and stream beside them, and what
    int8 loses against it. Needs the checkpoints' training cache on this machine (``cache``:
    another folder holding it); ``calib_n`` training scans calibrate the int8 model; each
    timing is the best of ``rounds``."""
    import tempfile

    import onnxruntime as ort
    import torch

    from .core.errors import ConfigError
    from .deploy.onnx import ExportError, export
    from .deploy.quantize import agreement, cache_scans, fold_data
    from .models.inference import forward, inference_dtype, load_model, prepare_for_inference, probabilities
    from .sim2real import PRECISION as PROBE_PRECISION

    if not ckpt:
        print("deploy: skipped (give --ckpt <best.ckpt> of a trained model)")
        return {}
    net, hp = load_model(ckpt)
    dm = fold_data(ckpt, cache)
    if reference:  # before minutes of measuring: the two must be tested on the same scans
        ref_net, ref_hp = load_model(reference)
        if not np.array_equal(fold_data(reference, cache).tensors("test")[0].numpy(),
                              dm.tensors("test")[0].numpy()):
            raise ConfigError(f"--reference {reference}: tested on other scans than --ckpt {ckpt} "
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
        out[f"deploy_{name}_latency_ms"] = _best_of(lambda: run(one), rounds, 20) * 1e3
        batch16 = _best_of(lambda: run(sixteen), max(rounds // 2, 1), 5)
        out[f"deploy_{name}_batch16_scans_per_s"] = 16 / batch16
        out[f"deploy_{name}_test_accuracy"] = accuracy(run, test)

    for name, dtype in (("torch_fp32", torch.float32), ("torch_predict", inference_dtype("auto"))):
        measure(name, torch_run(net, hp, dtype))
    with tempfile.TemporaryDirectory() as tmp:
        fp32, int8 = Path(tmp) / "m.onnx", Path(tmp) / "m8.onnx"
        export(net, hp, fp32)
        try:
            export(net, hp, int8, int8=(calib, held, "bench"))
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
            agree = agreement(fp32, int8, held)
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
    out["deploy_int8_same_category"] = agree["same_category"]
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
    from .api import load_model

    labels = _shared_dir() / "real_places.csv"
    if not labels.is_file():
        print(f"deploy: no probe ({labels} is not there; set MPO_SHARED_DIR)")
        return {}
    right = {}
    for name, (model, precision) in models.items():
        rows = load_model(model, precision).predict_many(labels=labels)
        right[name] = {r["file"] for r in rows if r["correct"] == 1}
    right["scans"] = {r["file"] for r in rows}
    return right


GOALS = {
    "projection_ms_per_scan": ("<=", 1.0),
    "projection_speedup_vs_loop": (">=", 200.0),
    "simulator_scans_per_s": (">=", 50.0),
    "train_overhead_ratio": (">=", 0.95),
    "cache_bytes_per_scan": ("<=", 52000.0),
    "cache_load_scans_per_s": (">=", 10000.0),
    "predict_latency_ms": ("<=", 25.0),
    "predict_latency_over_forward": ("<=", 1.5),
    "stream_scans_per_s": (">=", 100.0),
    "stream_int8_scans_per_s": (">=", 30.0),  # the deployment model on a CPU without fast bf16
    "bf16_speedup": (">=", 2.5),
    "gist_peak_growth_ratio": ("<=", 1.5),
    "nuscenes_read_ms": ("<=", 1.0),
    "pcap_rotations_per_s": (">=", 100.0),
    "bag_scans_per_s": (">=", 200.0),
    "figure_data_share_vgg": ("<=", 1 / 3),  # of a quick run: the figures' data, written at test
    "fusion_sweep_over_full_sweep": ("<=", 0.6),  # (96 + 8) / (2 x 96) trunk passes: 0.54
    "deploy_int8_same_category": (">=", 0.99),
    "deploy_int8_accuracy_loss_points": ("<=", 1.0),
    "deploy_int8_probe_lost": ("<=", 0.0),  # real probe scans fp32 gets right and int8 not
    "deploy_onnx_int8_stream_scans_per_s": (">=", 30.0),  # 3x a 10 Hz sensor, end to end
    "deploy_int8_stream_over_onnx_fp32": (">", 1.0),  # int8 only where it is the faster
    # against the model it replaces (--reference: the full-width fp32 one)
    "deploy_int8_loss_vs_reference_points": ("<=", 1.0),
    "deploy_int8_probe_lost_vs_reference": ("<=", 0.0),
}
BENCHES = {"projection": bench_projection, "simulator": bench_simulator, "cache": bench_cache,
           "predict": bench_predict, "training": bench_training, "callbacks": bench_callbacks,
           "figure_data": bench_figure_data, "fusion_sweep": bench_fusion_sweep,
           "channels_last": bench_channels_last, "gist": bench_gist, "precision": bench_precision,
           "readers": bench_readers, "checksum": bench_checksum, "onnx": bench_onnx,
           "stream": bench_stream, "deploy": bench_deploy, "peak": bench_peak}


def _machine() -> dict:
    """What the figures were measured on, written beside them (a run's ``machine``, as text)."""
    from .core.hardware import machine

    m = machine()
    return {"cpu": m["cpu"], "cpu_isa": m["isa"], "cpu_threads": str(m["threads"]),
            "torch": m["torch"], "numpy": np.__version__, "gpu": m["gpu"] or "none"}


def _print(figures: dict) -> bool:
    """One line per figure, with its goal where it has one; False if a goal was missed."""
    ok = True
    for key, value in figures.items():
        goal = GOALS.get(key)
        if isinstance(value, str) and key.endswith(("_failed", "_refused")):
            ok = False
            print(f"{key:34s} FAILED: {value}")
        elif isinstance(value, str):
            print(f"{key:34s} {value:>12s}")
        elif goal:
            op, target = goal
            met = {"<=": value <= target, ">=": value >= target, ">": value > target}[op]
            ok &= met
            print(f"{key:34s} {value:12.3f}   goal {op} {target:g}   {'ok' if met else 'MISSED'}")
        else:
            print(f"{key:34s} {value:12.3f}")
    sys.stdout.flush()
    return ok


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mpo_lightning.bench", description=__doc__)
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--only", nargs="*", choices=list(BENCHES), help="run only these")
    ap.add_argument("--ckpt", help="a trained checkpoint, for the precision and deploy figures")
    ap.add_argument("--reference", help="deploy: the checkpoint --ckpt would replace (same fold; "
                    "the full-width fp32 model), measured beside it")
    args = ap.parse_args(argv)
    results: dict = _machine()
    ok = _print(results)
    names = args.only or list(BENCHES)
    failed = {}
    for i, name in enumerate(names, 1):  # printed as each finishes: the whole set takes minutes
        print(f"# [{i}/{len(names)}] {name}", flush=True)
        try:
            figures = (BENCHES[name](args.ckpt) if name == "precision"
                       else BENCHES[name](args.ckpt, args.reference) if name == "deploy"
                       else BENCHES[name]())
        except Exception as exc:  # one failing part loses its own figures, not the others'
            if not isinstance(exc, MPOError):
                log.exception("bench %s failed", name)
            figures = {f"{name}_failed": f"{type(exc).__name__}: {exc}"}
            failed[name] = figures[f"{name}_failed"]
        ok &= _print(figures)
        results.update(figures)
    if failed:
        print(f"failed: {', '.join(failed)} (the other figures were measured)", flush=True)
    if args.json:
        from .core.io import atomic_write_json

        atomic_write_json(args.json, {"results": results, "goals": {k: list(v) for k, v in GOALS.items()}})
    return 0 if ok else 1


def cli() -> None:
    """The console script."""
    run_tool(main)


if __name__ == "__main__":
    cli()
