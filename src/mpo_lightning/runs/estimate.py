"""The plan's bound of a table's wall time, measured on this machine before anything trains:
each model's training step, and its test per scan (the test pass, the rotation sweep's trunk
passes and Grad-CAM's backward passes, which the quick and paper profiles spend as long on as
a fusion's training), on random scans of the run's shape, untrained weights. The adaptive
fusion's gate steps on its members' outputs, which it computes once before (and, for
``model.gate_data=oof``, cross-fitted copies of its members train first)."""

from __future__ import annotations

import copy
import math
import time

from omegaconf import OmegaConf

FIXED_EXAMPLES = 6 * 4  # Grad-CAM's fixed scans at test: one per category, four quarter turns


def split_sizes(cfg) -> dict[str, int]:
    """The run's train / val / test scans, split as the data module splits them
    (``data.val_split``), from the preset's scan counts: the cache need not exist yet."""
    import numpy as np

    from ..data.folds import fold_split
    from ..data.synthetic.simulator import scans_per_set

    counts = scans_per_set(cfg.data.preset)  # (categories, sets)
    cells = np.indices(counts.shape).reshape(2, -1)
    category, scan_set = (np.repeat(i, counts.ravel()) for i in cells)
    split = fold_split(category, scan_set, int(cfg.fold), cfg.data.val_split,
                       float(cfg.data.val_fraction), int(cfg.data.split_seed))
    return {k: len(v) for k, v in split.items()}


def untrained(cfg):
    """The run's network with random weights; a member fusion's members are built from their
    model names (``model.members.<modality>.model``) at the profile's width, since their
    checkpoints may not exist yet: the cost of a pass does not depend on the weights."""
    from ..data.inputs import CHANNELS
    from ..models import create, model_spec

    spec = model_spec(cfg.model.name)
    kwargs = {k: v for k, v in OmegaConf.to_container(cfg.model, resolve=True).items() if k != "name"}
    if spec.needs_members:
        members = kwargs.pop("members")
        nets = [create(members[m]["model"], in_channels=1, width=float(cfg.model_width)).eval()
                for m in ("depth", "reflectance")]
        return spec.builder(*nets, **kwargs)
    return create(cfg.model.name, in_channels=len(CHANNELS[cfg.data.modality]), **kwargs)


def _timed(fn, warmup: bool = True) -> float:
    if warmup:
        fn()  # oneDNN builds its kernels for a shape on the first call
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def time_model(cfg) -> dict[str, float]:
    """Seconds per training step (0: nothing trains, as softmax average), per scan of an
    evaluation pass (validation and the test itself), and per test scan of the figure data
    (the rotation sweep at ``callbacks.rotation.step_deg``, in trunk passes as
    :func:`~mpo_lightning.models.shifts.trunk_passes` counts them, and Grad-CAM)."""
    import torch

    from ..callbacks.rotation import rotation_shifts
    from ..data.inputs import CHANNELS
    from ..models.inference import prepare_for_inference
    from ..models.shifts import trunk_passes
    from ..models.timing import bare_loop_images_per_s
    from ..viz.gradcam import class_maps

    net = untrained(cfg)
    bf16 = str(cfg.trainer.precision).startswith("bf16")
    c, batch = len(CHANNELS[cfg.data.modality]), int(cfg.data.batch_size)
    x, y = torch.rand(batch, c, 32, 384), torch.randint(0, 6, (batch,))
    step, members = 0.0, {}

    def step_s(model, xs):  # one step to warm up, two timed: an estimate of hours needs no more
        return batch / bare_loop_images_per_s(model, xs, y, batch, 2, bf16,
                                              channels_last=cfg.perf.channels_last, warmup=1)

    if getattr(net, "gate_data", None):  # the gate steps on its members' outputs
        from ..models.gate_data import member_outputs

        inputs = member_outputs(net, x, batch, bf16)
        step = _timed(lambda: _gate_step(net, inputs, y), warmup=True)
        if net.gate_data == "oof":  # and each cross-fitted member trains as its member did
            members = {m: step_s(copy.deepcopy(getattr(net, f"{m}_model")).requires_grad_(True),
                                 x[:, i:i + 1]) for i, m in enumerate(("depth", "reflectance"))}
    elif any(p.requires_grad for p in net.parameters()):
        step = step_s(net, x)
    net.eval()
    # a batch as the test's, of at most 32 scans: a pass's cost grows with them on a CPU, and
    # each timing then takes a fraction of a second
    n = min(int(cfg.data.eval_batch_size), split_sizes(cfg)["test"], 32)
    xe, ye = torch.rand(n, c, 32, 384), torch.randint(0, 6, (n,))
    callbacks, figures = cfg.get("callbacks") or {}, 0.0
    with torch.inference_mode(), torch.autocast("cpu", torch.bfloat16, enabled=bf16):
        evaluate = _timed(lambda: net(xe)) / n
        if callbacks.get("rotation"):
            _, shifts, _ = rotation_shifts(float(callbacks.rotation.step_deg), x.shape[-1])
            fast = prepare_for_inference(net)
            for module, passes in trunk_passes(fast, shifts.tolist(), x.shape[-1]):
                # a member fusion's members take one channel each; a whole pass bounds a trunk's
                xm = (xe if module is fast else xe[:, :1]).contiguous(memory_format=torch.channels_last)
                figures += passes * _timed(lambda m=module, xm=xm: m(xm)) / n
    if callbacks.get("gradcam"):  # a backward pass per stream: a few scans tell, unwarmed
        layer, k = callbacks.gradcam.get("layer", "pool5"), min(n, 16)
        figures += _timed(lambda: class_maps(net, [(xe[:k], ye[:k])], 6, layer, size=None),
                          warmup=False) / k
    return {"step_s": step, "eval_scan_s": evaluate, "figures_scan_s": figures,
            "member_step_s": members}


def _gate_step(net, inputs, y) -> None:
    import torch.nn.functional as F

    net.train()
    F.cross_entropy(net(inputs), y).backward()


def gate_seconds(cfg, timing: dict, n: dict[str, int]) -> tuple[float, int]:
    """What the adaptive fusion's gate costs before it trains (the members over every view of
    its scans; for ``oof``, each cross-fitted copy's training, as many steps as ``trainer.max_epochs``
    give its member, and its scoring) and how many rows it then steps through an epoch."""
    m = cfg.model
    views, batch = int(m.get("gate_views", 1)), int(cfg.data.batch_size)
    scans = n["val"] if m.get("gate_data") == "val" else n["train"]
    seconds = views * scans * timing["eval_scan_s"]
    typicality = m.get("gate_typicality") or m.get("gate_input") == "probs+typicality"
    if m.get("gate_data") == "val" and typicality:  # its reference: the training scans
        seconds += n["train"] * timing["eval_scan_s"]
    if m.get("gate_data") == "oof":
        k = int(m.get("gate_folds", 2))  # each copy as many steps as its member (at most)
        epochs = math.ceil(int(cfg.trainer.max_epochs) * k / (k - 1))
        steps = k * math.ceil(scans * (k - 1) / k / batch) * epochs
        seconds += steps * sum(timing["member_step_s"].values())
        seconds += views * scans * timing["eval_scan_s"]  # each view scored by the copies
    return seconds, views * scans


def run_seconds(cfg, timing: dict[str, float]) -> dict[str, float]:
    """One run's bound: every epoch up to ``trainer.max_epochs`` with its validation pass,
    then the test with its figure data."""
    n = split_sizes(cfg)
    epochs = int(cfg.trainer.max_epochs) if timing["step_s"] else 0
    before, rows = 0.0, n["train"]
    if cfg.model.get("gate_data"):
        before, rows = gate_seconds(cfg, timing, n)
    val = 0 if cfg.model.get("gate_data") == "val" else n["val"]  # the gate's own data then
    train = before + epochs * (math.ceil(rows / int(cfg.data.batch_size)) * timing["step_s"]
                               + val * timing["eval_scan_s"])
    fixed = FIXED_EXAMPLES if (cfg.get("callbacks") or {}).get("gradcam") else 0
    test = (n["test"] * (timing["eval_scan_s"] + timing["figures_scan_s"])
            + fixed * timing["figures_scan_s"])
    return {"train": train, "test": test}


def _architecture(cfg) -> str:
    """``model`` with each member's checkpoint left out (a path per fold): what a pass costs."""
    model = OmegaConf.to_container(cfg.model, resolve=True)
    if "members" in model:
        model["members"] = {m: spec.get("model") for m, spec in model["members"].items()}
    return str(model)


def estimate(runs: list[dict], timer=time_model) -> dict | None:
    """The wall time of the runs not yet done, training and testing apart, and per model
    (``by_model``: the sum of both); None for scan folders, whose size is known only once they
    are ingested. One timing per shape that costs the same (depth and reflectance, one channel
    each, time alike)."""
    from ..data.inputs import CHANNELS

    timings: dict = {}
    total: dict = {"train": 0.0, "test": 0.0, "by_model": {}}
    for r in runs:
        if r["done"]:
            continue
        cfg = r["cfg"]
        if cfg.data.source != "synthetic":
            return None
        callbacks = cfg.get("callbacks") or {}
        key = (_architecture(cfg), len(CHANNELS[cfg.data.modality]), cfg.data.batch_size,
               cfg.data.eval_batch_size, str(cfg.trainer.precision), cfg.perf.channels_last,
               str(callbacks.get("rotation")), str(callbacks.get("gradcam")))
        if key not in timings:
            timings[key] = timer(cfg)
        seconds = run_seconds(cfg, timings[key])
        for part in ("train", "test"):
            total[part] += seconds[part]
        name = cfg.model.name
        total["by_model"][name] = total["by_model"].get(name, 0.0) + seconds["train"] + seconds["test"]
    return total
