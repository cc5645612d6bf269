"""The training benches: a step against the bare loop, the callbacks and the figures' data at
test, the fusions' rotation sweep, channels-last, predict's bf16 against fp32, and the
machine's own GEMM peak."""

from __future__ import annotations

import math
import time

import numpy as np

from ..data.projection import to_panorama
from . import register
from .timing import best_of


@register("callbacks")
def bench_callbacks(n: int = 256) -> dict:
    """Extra test-time work of the default callbacks, full-width vgg, this machine."""
    import torch

    from ..callbacks.rotation import shift_correct
    from ..core.hardware import default_precision, use_channels_last
    from ..models import create
    from ..models.inference import prepare_for_inference
    from ..viz.gradcam import gradcam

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


@register("figure_data", goals={
    "figure_data_share_vgg": ("<=", 1 / 3),  # of a quick run: the figures' data, written at test
})
def bench_figure_data(test_scans: int = 120, train_scans: int = 1080, epochs: int = 8) -> dict:
    """What a quick run writes at test for the paper's figures (the 96-angle rotation sweep of
    its test split, Grad-CAM's sums and the rotated fixed examples), as a share of the whole
    run (its training estimated from the bare loop's step time: 8 epochs of 1,080 scans at
    the quick profile's filters x 0.5), in this machine's precision: the full sweep (``vgg``)
    and the periodic one (``vgg_hcc_rwmp``: one 30 deg period computed)."""

    import torch

    from ..callbacks.rotation import rotation_shifts, shift_correct
    from ..core.hardware import default_precision
    from ..models import create
    from ..models.inference import prepare_for_inference
    from ..models.timing import bare_loop_images_per_s
    from ..viz.gradcam import class_maps, rotated_maps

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


@register("fusion_sweep", goals={
    "fusion_sweep_over_full_sweep": ("<=", 0.6),  # (96 + 8) / (2 x 96) trunk passes: 0.54
})
def bench_fusion_sweep(scans: int = 32) -> dict:
    """A member fusion's 96-angle sweep (softmax average of ``vgg`` and ``vgg_hcc_rwmp``, the
    quick profile's width, this machine's precision): each member shifted its own way (the
    HCC member's trunk 8 times, the other's 96) against the input rolled through the whole
    fusion at every angle, on the same scans; the counts must be the same."""
    import torch

    from ..callbacks.rotation import rotation_shifts, shift_correct
    from ..core.hardware import default_precision
    from ..models import SoftmaxAverage, create
    from ..models.inference import prepare_for_inference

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


@register("training", goals={
    "train_overhead_ratio": (">=", 0.95),
    "bf16_speedup": (">=", 2.5),
})
def bench_training(width: float | None = None, steps: int = 40, batch: int = 64) -> dict:
    """Lightning fit on the DataModule (on-device augmentation included) against a bare loop,
    same model, batch, data and device (the GPU when there is one: full-width vgg there,
    width 0.5 on a CPU), in the same process; and bf16 against fp32 on a CPU that does bf16 fast."""
    import lightning as L
    import torch

    from ..core.hardware import cpu_has_fast_bf16, default_precision, use_channels_last
    from ..models import create
    from ..models.module import PlaceClassifier
    from ..models.timing import bare_loop_images_per_s, sync
    from ..runs.config import compose_train, datamodule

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


@register("channels_last")
def bench_channels_last(steps: int = 6, batch: int = 64) -> dict:
    """Training images/s with channels_last over the default layout, per model and width, in
    the CPU's training precision (what ``perf.channels_last: auto`` is based on)."""
    import torch

    from ..core.hardware import default_precision
    from ..models import create
    from ..models.timing import bare_loop_images_per_s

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


@register("precision", options=("ckpt",))
def bench_precision(ckpt: str | None = None, per_category: int = 15) -> dict:
    """``predict``'s bf16 weights against fp32 on a trained checkpoint (``ckpt=``): the same
    category, and how far the probabilities move, on ``per_category`` simulated scans of each
    category from set 0 (fold 0's test set)."""
    import torch

    from ..data.synthetic.simulator import simulate_scan
    from ..models.inference import forward, load_model, prepare_for_inference, probabilities

    if not ckpt:
        print("precision: skipped (give ckpt=<best.ckpt> of a trained model)")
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


def gemm_per_s(dtype, n: int = 2048) -> float:
    """This machine's own GEMM rate (multiply-adds x 2 per second) at ``dtype``, all threads:
    the peak that the model's figures are a fraction of."""
    import torch

    a, b = torch.randn(n, n, dtype=dtype), torch.randn(n, n, dtype=dtype)
    return 2 * n ** 3 / best_of(lambda: torch.mm(a, b), 3, 5)


def int8_gemm_per_s(n: int = 1024) -> float:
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
    return 2 * n ** 3 / best_of(lambda: session.run(None, {"a": a}), 3, 5)


@register("peak")
def bench_peak(batch: int = 64) -> dict:
    """Full-width ``vgg`` as a fraction of this machine's own GEMM peak: GFLOP per image from
    torch's FlopCounter (forward; forward + backward for a training step) x images/s ÷ the
    fp32 (and bf16, int8 where fast) GEMM rate measured here. The "close to the limit" figures
    of a CPU without fast bf16 hold, or not, on any machine."""
    import torch
    import torch.nn.functional as F
    from torch.utils.flop_counter import FlopCounterMode

    from ..core.hardware import cpu_has_fast_bf16
    from ..models import create
    from ..models.inference import forward, prepare_for_inference
    from ..models.timing import bare_loop_images_per_s

    net = create("vgg")
    x1 = torch.zeros(1, 1, 32, 384)
    with FlopCounterMode(display=False) as fwd:
        net.eval()(x1)
    net.train()
    with FlopCounterMode(display=False) as train:
        F.cross_entropy(net(torch.zeros(2, 1, 32, 384)), torch.zeros(2, dtype=torch.long)).backward()
    gflop_fwd, gflop_train = fwd.get_total_flops() / 1e9, train.get_total_flops() / 2e9
    peak = {"fp32": gemm_per_s(torch.float32) / 1e9}
    if cpu_has_fast_bf16():
        peak["bf16"] = gemm_per_s(torch.bfloat16) / 1e9
    peak["int8_onnxruntime"] = int8_gemm_per_s() / 1e9
    prepared = prepare_for_inference(net)
    b16 = torch.rand(16, 1, 32, 384)
    infer1 = 1 / best_of(lambda: forward(prepared, x1), 5, 20)
    infer16 = 16 / best_of(lambda: forward(prepared, b16), 3, 5)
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
