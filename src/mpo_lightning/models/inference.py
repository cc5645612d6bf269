"""A trained checkpoint's network made ready for inference (``predict``, ``explain``, the
bench): loaded in eval mode, batch norm folded, channels_last, bf16 weights where fast."""

from __future__ import annotations

import copy
from pathlib import Path

import torch

from ..core.errors import ConfigError


def load_model(ckpt: str | Path, trust: bool = False):
    """The checkpoint's model in eval mode and fp32, as trained (Grad-CAM needs it so);
    ``trust``: unpickle it the unsafe way (``trust_checkpoint=true``)."""
    from . import load_checkpoint_model

    if not Path(ckpt).is_file():
        raise ConfigError(f"ckpt={ckpt}: no such file")
    net, hp = load_checkpoint_model(ckpt, trust)
    return net.eval(), hp


def inference_dtype(precision: str = "auto") -> torch.dtype:
    """Weights' dtype for CPU inference. ``auto``: bf16 where the CPU has AMX / AVX-512 bf16
    (as training's default precision there), fp32 elsewhere."""
    from ..core.hardware import cpu_has_fast_bf16

    if precision == "auto":
        precision = "bf16" if cpu_has_fast_bf16() else "32"
    if precision not in ("bf16", "32"):
        raise ConfigError(f"precision={precision}: choose auto, bf16 or 32")
    return torch.bfloat16 if precision == "bf16" else torch.float32


def prepare_for_inference(net: torch.nn.Module, dtype: torch.dtype = torch.float32) -> torch.nn.Module:
    """Batch norm folded into the conv / linear layer before it (in a Sequential, or a
    module's ``convK`` / ``bnK`` pair as in ResNet's blocks), ReLUs moved behind the max
    pools, channels_last (oneDNN's fastest layout at batch 1) and weights in ``dtype``. bf16
    weights rather than autocast: no per-layer casts, so the VGG takes ~5 ms a scan on an AMX
    CPU instead of ~8."""
    from torch.nn.utils.fusion import fuse_conv_bn_eval, fuse_linear_bn_eval

    net = copy.deepcopy(net).eval()
    pairs = ((torch.nn.Conv2d, torch.nn.BatchNorm2d, fuse_conv_bn_eval),
             (torch.nn.Linear, torch.nn.BatchNorm1d, fuse_linear_bn_eval))
    for seq in [m for m in net.modules() if isinstance(m, torch.nn.Sequential)]:
        names = list(seq._modules)
        for a, b in zip(names, names[1:]):
            first, second = seq._modules[a], seq._modules[b]
            for layer, norm, fuse in pairs:
                if type(second) is norm and isinstance(first, layer) and second.track_running_stats:
                    seq._modules[a], seq._modules[b] = fuse(first, second), torch.nn.Identity()
    for module in list(net.modules()):  # ResNet's convK -> bnK pairs, called as bnK(convK(x))
        for k in range(1, 4):
            conv, norm = getattr(module, f"conv{k}", None), getattr(module, f"bn{k}", None)
            if isinstance(conv, torch.nn.Conv2d) and type(norm) is torch.nn.BatchNorm2d and \
                    norm.track_running_stats:
                setattr(module, f"conv{k}", fuse_conv_bn_eval(conv, norm))
                setattr(module, f"bn{k}", torch.nn.Identity())
    _relu_after_pool(net)
    return net.to(dtype=dtype, memory_format=torch.channels_last)


class MaxPool2x2ReLU(torch.nn.Module):
    """``relu(max_pool2d(x, 2, 2))`` as three elementwise maxima of strided views, in place:
    the same values, faster than oneDNN's pooling of a channels_last bf16 map, which computes
    indices too (full-width VGG at batch 16 here: 5.1 -> 3.6 ms a scan); odd sizes go to
    ``max_pool2d``."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] % 2 or x.shape[-2] % 2:
            return torch.nn.functional.max_pool2d(x, 2, 2).clamp_min_(0)
        out = torch.maximum(x[..., 0::2, 0::2], x[..., 0::2, 1::2])
        torch.maximum(out, x[..., 1::2, 0::2], out=out)
        torch.maximum(out, x[..., 1::2, 1::2], out=out)
        return out.clamp_min_(0)


def _relu_after_pool(net: torch.nn.Module) -> None:
    """A ReLU that ends a block followed by a 2 x 2 max pool moves behind the pool: the same
    outputs (both are monotone, so max(relu(a), relu(b)) = relu(max(a, b))) on a quarter of
    the values, and the pool becomes :class:`MaxPool2x2ReLU`; together ~40 % off the VGG's
    forward pass on this CPU."""
    for seq in [m for m in net.modules() if isinstance(m, torch.nn.Sequential)]:
        names = list(seq._modules)
        for a, b in zip(names, names[1:]):
            block, pool = seq._modules[a], seq._modules[b]
            if isinstance(block, torch.nn.Sequential) and len(block) and \
                    type(block[-1]) is torch.nn.ReLU and type(pool) is torch.nn.MaxPool2d and \
                    pool.kernel_size in (2, (2, 2)) and pool.stride in (2, (2, 2)) and \
                    pool.padding in (0, (0, 0)) and pool.dilation in (1, (1, 1)) and not pool.ceil_mode:
                block[len(block) - 1] = torch.nn.Identity()
                seq._modules[b] = MaxPool2x2ReLU()


@torch.inference_mode()
def forward(net: torch.nn.Module, x: torch.Tensor) -> torch.Tensor:
    """Outputs in fp32 of a model from :func:`prepare_for_inference` on a (N, C, H, W) batch."""
    dtype = next(net.parameters()).dtype
    return net(x.to(dtype).contiguous(memory_format=torch.channels_last)).float()


def probabilities(out: torch.Tensor, model_name: str) -> torch.Tensor:
    """Class probabilities from a model's outputs: logits, or log-probabilities where the
    model's spec says so."""
    from .registry import model_spec

    return out.float().exp() if model_spec(model_name).log_probs else out.float().softmax(-1)


def load_predictor(model: str | Path, precision: str = "auto", trust: bool = False, adapt=None):
    """``(x -> class probabilities, hyper-parameters)`` of a checkpoint, made ready for
    inference, or of an exported ``.onnx`` model run by ONNX Runtime (fp32). ``adapt``:
    ``(net, hp) -> net``, applied to the checkpoint's network before it is made ready
    (batch norm's statistics re-estimated: :mod:`mpo_lightning.models.adapt`)."""
    if str(model).endswith(".onnx"):
        if adapt is not None:
            raise ConfigError(f"ckpt={model}: adapt= re-estimates batch norm, which an exported "
                              "model has folded into its weights: give the checkpoint")
        return onnx_predictor(Path(model))
    dtype = inference_dtype(precision)
    net, hp = load_model(model, trust)
    if adapt is not None:
        net = adapt(net, hp)
    net = prepare_for_inference(net, dtype)
    return (lambda x: probabilities(forward(net, x), hp["model_name"])), hp


def onnx_predictor(path: Path):
    """An exported model (``python -m mpo_lightning.export``) and what its metadata says."""
    import json

    import onnxruntime as ort

    if not path.is_file():
        raise ConfigError(f"ckpt={path}: no such file")
    try:
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        meta = session.get_modelmeta().custom_metadata_map
        hp = {"class_names": json.loads(meta["class_names"]), "model_name": meta["model_name"],
              "modality": meta["modality"], "input_sensor": json.loads(meta["sensor"]),
              "input_intensity_scale": json.loads(meta["intensity_scale"]),
              "input_reflectance": meta.get("reflectance", "raw")}  # older exports: raw
    except KeyError as exc:
        raise ConfigError(f"{path}: not exported by mpo_lightning.export (no {exc} in its "
                          "metadata)") from None
    except Exception as exc:  # ONNX Runtime's own errors have no common base class
        raise ConfigError(f"{path}: not a readable ONNX model ({str(exc).splitlines()[0][:200]})"
                          ) from None

    def run(x: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(session.run(None, {"panorama": x.float().numpy()})[0])

    return run, hp
