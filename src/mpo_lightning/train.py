"""``python -m mpo_lightning.train``: fit and test one fold; ``-m fold=0..9`` sweeps folds.

Writes ``metrics.json`` (atomically), checkpoints and TensorBoard events into
``<paths.output_root>/<experiment>/<model>/<modality>/fold=<k>/``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
import sys
import time
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from .errors import ConfigError, MPOError
from .sweep import record_failure, summarize, write_status
from .utils import atomic_write_json, default_deterministic, default_precision

log = logging.getLogger("mpo_lightning.train")
OmegaConf.register_new_resolver("mpo_precision", default_precision, replace=True)
OmegaConf.register_new_resolver("mpo_deterministic", default_deterministic, replace=True)
OmegaConf.register_new_resolver("mpo_cuda", lambda: __import__("torch").cuda.is_available(),
                                replace=True)

_RANGE = re.compile(r"^([A-Za-z_][\w.@/+~-]*)=(-?\d+)\.\.(-?\d+)$")


def rewrite_ranges(argv: list[str]) -> list[str]:
    """``key=a..b`` -> ``key=range(a,b+1)`` (inclusive), which Hydra's grammar understands."""
    out = []
    for arg in argv:
        m = _RANGE.match(arg)
        out.append(f"{m[1]}=range({m[2]},{int(m[3]) + 1})" if m else arg)
    return out


def _quiet_lightning_console() -> None:
    """Lightning adds its own console handlers; under Hydra its records already reach the
    root logger (console and the run's log file), so every line would print twice."""
    for name in ("lightning.pytorch", "lightning.fabric"):
        lg = logging.getLogger(name)
        for h in list(lg.handlers):
            if isinstance(h, logging.StreamHandler) and not isinstance(h, logging.FileHandler):
                lg.removeHandler(h)


def config_key(cfg: DictConfig) -> str:
    """What decides a run's result: the resolved config without paths and worker counts."""
    c = OmegaConf.to_container(cfg, resolve=True)
    for k in ("paths", "run_dir", "perf"):  # where things go and how fast, not what comes out
        c.pop(k, None)
    for k in ("cache_dir", "workers", "on_device"):
        c.get("data", {}).pop(k, None)
    c.get("trainer", {}).pop("benchmark", None)
    return hashlib.sha1(json.dumps(c, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _finished(metrics_path: Path, key: str) -> dict | None:
    try:
        old = json.loads(metrics_path.read_text())
    except (OSError, ValueError):
        return None
    return old if old.get("config_key") == key else None



def use_channels_last(net, setting) -> bool:
    """``perf.channels_last``: true, false or auto. Auto: channels_last unless a conv has
    fewer than 16 filters. Measured on an AMX CPU in bf16, it trains vgg 35-40 % faster at
    widths 0.25-1 and ResNet-20 10-30 % faster, but vgg at width 0.125 (8 filters) 19 %
    slower; cuDNN's tensor-core convolutions also prefer it."""
    import torch

    if isinstance(setting, bool):
        return setting
    if setting != "auto":
        raise ConfigError(f"perf.channels_last={setting!r}: choose true, false or auto")
    filters = [m.out_channels for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    return bool(filters) and min(filters) >= 16


def train(cfg: DictConfig) -> dict:
    import lightning as L
    import torch
    from hydra.utils import instantiate

    from . import CATEGORIES
    from .data.datamodule import CHANNELS
    from .lit import PlaceClassifier
    from .models import create

    _quiet_lightning_console()
    run_dir = Path(cfg.run_dir)
    key = config_key(cfg)
    done = _finished(run_dir / "metrics.json", key)
    if done is not None:
        log.info("skipping: %s exists for this config (delete it to run again)",
                 run_dir / "metrics.json")
        return {**done, "skipped": True}
    L.seed_everything(cfg.seed, workers=True)
    model_kwargs = {k: v for k, v in OmegaConf.to_container(cfg.model, resolve=True).items()
                    if k != "name"}
    in_channels = len(CHANNELS.get(cfg.data.modality, [0]))
    datamodule = instantiate(cfg.data)
    data_fingerprint = datamodule.fingerprint()
    for spec in (model_kwargs.get("members") or {}).values():  # members must match fold and data
        spec.update(fold=int(cfg.fold), data_fingerprint=data_fingerprint)
    net = create(cfg.model.name, in_channels=in_channels, num_classes=len(CATEGORIES),
                 **model_kwargs)
    perf = cfg.get("perf") or {}
    if use_channels_last(net, perf.get("channels_last", "auto")):
        net = net.to(memory_format=torch.channels_last)
        datamodule.channels_last = True
    if perf.get("compile"):
        net = torch.compile(net)  # Grad-CAM unwraps it (``_orig_mod``)
    module = PlaceClassifier(net, **cfg.optim, class_names=list(CATEGORIES),
                             model_name=cfg.model.name, modality=cfg.data.modality,
                             in_channels=in_channels, model_kwargs=model_kwargs,
                             fold=int(cfg.fold), data_fingerprint=data_fingerprint)
    callbacks = [instantiate(c) for c in (cfg.get("callbacks") or {}).values() if c]
    loggers = [instantiate(c) for c in (cfg.get("logger") or {}).values() if c]
    trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False)

    start = time.time()
    best = None
    if getattr(net, "trainable", True):
        last = run_dir / "checkpoints" / "last.ckpt"
        resume = str(last) if last.is_file() else None
        if resume:
            log.info("resuming from %s", last)
        trainer.fit(module, datamodule=datamodule, ckpt_path=resume, weights_only=False)
        best = getattr(trainer.checkpoint_callback, "best_model_path", "") or None
    else:  # softmax average: nothing to train, evaluate the members' mean
        log.info("%s has no trainable parameters: testing only", cfg.model.name)
    trainer.test(module, datamodule=datamodule, ckpt_path=best, weights_only=False)
    results = module.test_results
    metrics = {
        "model": cfg.model.name,
        "modality": cfg.data.modality,
        "fold": int(cfg.fold),
        "total": float(trainer.callback_metrics["test/acc"]) * 100,
        "test_loss": float(trainer.callback_metrics["test/loss"]),
        "per_category": results["per_category"],
        "confusion": results["confusion"],
        **({"gate_weights": results["gate_weights"]} if "gate_weights" in results else {}),
        **({"rotation": module.rotation_results} if hasattr(module, "rotation_results") else {}),
        "n_test": datamodule.counts["test"],
        "n_train": datamodule.counts["train"],
        "n_val": datamodule.counts["val"],
        "epochs": int(trainer.current_epoch),
        "start_epoch": module.start_epoch,  # > 0: resumed from last.ckpt at that epoch
        "start_global_step": module.start_global_step,
        "best_checkpoint": best,
        "precision": str(trainer.precision),
        "data_fingerprint": data_fingerprint,
        "wall_s": round(time.time() - start, 2),
        "config_key": key,
        "config": OmegaConf.to_container(cfg, resolve=True),
    }
    if trainer.is_global_zero:  # under DDP every rank runs this function
        atomic_write_json(run_dir / "metrics.json", metrics)
    log.info("fold %d %s/%s: test accuracy %.2f %% -> %s", cfg.fold, cfg.model.name,
             cfg.data.modality, metrics["total"], run_dir / "metrics.json")
    return metrics


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def _hydra_main(cfg: DictConfig) -> float | None:
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    hc = HydraConfig.get()
    run_dir = Path(cfg.run_dir)
    try:
        metrics = train(cfg)
    except Exception as exc:
        record_failure(run_dir, exc, list(hc.overrides.task))
        if hc.mode == RunMode.MULTIRUN:
            log.error("job failed: %s (see %s)", exc, run_dir / "error.txt")
            raise  # Hydra records the failure; the other jobs of the sweep still run
        if isinstance(exc, MPOError):  # a user-fixable problem: one line, no stack trace
            log.error("%s", exc)
            sys.exit(2)
        raise
    write_status(run_dir, "skipped" if metrics.get("skipped") else "completed",
                 overrides=list(hc.overrides.task), total=metrics["total"])
    return metrics["total"]


def main() -> None:
    sys.argv = [sys.argv[0], *rewrite_ranges(sys.argv[1:])]
    code = 0
    try:
        _hydra_main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    failed = summarize()
    sys.exit(code or (1 if failed else 0))


if __name__ == "__main__":
    main()
