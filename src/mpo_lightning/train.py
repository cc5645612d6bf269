"""``python -m mpo_lightning.train``: fit and test one fold; ``-m fold=0..9`` sweeps folds.

Writes ``metrics.json`` (atomically), checkpoints and TensorBoard events into
``<paths.output_root>/<experiment_name>/<model>/<modality>/fold=<k>/``.
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import asdict
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from .core.cli import expand_ranges, user_errors
from .core.errors import ConfigError, MPOError
from .core.hardware import machine, use_channels_last
from .core.io import atomic_write_json
from .runs import config as _resolvers  # noqa: F401  (the config's resolvers)
from .runs.config import datamodule as data_module
from .runs.lock import RunLocked, run_lock
from .runs.resume import config_keys, damaged_aside, finished_metrics, resume_checkpoint
from .runs.sigterm import EXIT_CODE, is_sigterm, stop_at_once
from .runs.status import record_failure, summarize, write_status

log = logging.getLogger("mpo_lightning.train")

def _quiet_lightning_console() -> None:
    """Lightning adds its own console handlers; under Hydra its records already reach the
    root logger (console and the run's log file), so every line would print twice."""
    for name in ("lightning.pytorch", "lightning.fabric"):
        lg = logging.getLogger(name)
        for h in list(lg.handlers):
            if isinstance(h, logging.StreamHandler) and not isinstance(h, logging.FileHandler):
                lg.removeHandler(h)


def without_validation(cfg: DictConfig) -> None:
    """``data.val_split=none`` leaves nothing to validate on, so nothing may watch validation:
    early stopping goes, ``best.ckpt`` (what test uses and fusion members load) ranks by epoch,
    so it holds the last epoch's weights, and Lightning skips the validation loop. The
    schedule is then fixed: every one of ``trainer.max_epochs`` runs."""
    from omegaconf import open_dict

    if cfg.get("optimized_metric") == "best_val_loss":
        raise ConfigError("data.val_split=none leaves no validation loss for "
                          "optimized_metric=best_val_loss (hparams_search) to minimise")
    with open_dict(cfg):
        for name, c in (cfg.get("callbacks") or {}).items():
            if not c or not str(c.get("monitor") or "").startswith("val/"):
                continue
            if str(c.get("_target_", "")).endswith("ModelCheckpoint"):
                c.monitor, c.mode = "epoch", "max"  # not None: last.ckpt's callback has that key
            else:
                cfg.callbacks[name] = None
        cfg.trainer.limit_val_batches = 0
    log.info("data.val_split=none: no validation; training on every set but the test one for "
             "all %s epochs, testing the last epoch's weights", cfg.trainer.max_epochs)


def _within(path: str | None, run_dir: Path) -> str | None:
    """``path`` relative to the run's folder where it lies inside it (as best.ckpt does)."""
    if not path:
        return path
    try:
        return str(Path(path).resolve().relative_to(run_dir.resolve()))
    except ValueError:
        return str(path)


def gate_training_data(cfg: DictConfig, net, datamodule, members: dict, trainer):
    """The adaptive fusion's gate data (``model.gate_data``), built from the set-up fold."""
    from .models.gate_data import gate_datamodule

    if net.gate_data == "oof" and trainer.world_size > 1:
        raise ConfigError("model.gate_data=oof trains its cross-fitted members in this process: "
                          "run it on one device (trainer.devices=1)")
    datamodule.prepare_data()
    datamodule.setup("fit")
    t = cfg.trainer
    sub = {"accelerator": t.get("accelerator", "auto"), "devices": 1,
           "precision": t.get("precision", "32-true"), "deterministic": t.get("deterministic"),
           "benchmark": t.get("benchmark")}
    gate = gate_datamodule(net, datamodule, members, Path(cfg.run_dir), sub, int(cfg.seed))
    if getattr(net, "typicality", None) is not None:  # on the members' training scans, one view
        net.fit_typicality(*gate.reference)
        log.info("model.gate_typicality=%g: each member's class means and covariance from its "
                 "%d training scans", net.gate_typicality, len(gate.reference[1]))
    return gate


def train(cfg: DictConfig) -> dict:
    from .models import model_spec

    model_spec(cfg.model.name)  # a misspelt model: one line before Lightning's import (~10 s)
    import lightning as L
    import torch
    from hydra.utils import instantiate

    from . import CATEGORIES
    from .callbacks import (
        BatchNormWarmStart,
        ConfusionMatrix,
        EpochLines,
        FitStart,
        GateWeights,
        PreviousCheckpoint,
        averaging,
        collect_reports,
    )
    from .data.inputs import CHANNELS
    from .models import create
    from .models.checkpoints import safe_loading
    from .models.module import PlaceClassifier

    _quiet_lightning_console()
    run_dir = Path(cfg.run_dir)
    parent = None
    if cfg.get("init_from"):  # its path and key are part of this run's key: read it first
        from omegaconf import open_dict

        from .models.parents import read_parent

        parent = read_parent(cfg.init_from, bool(cfg.get("trust_checkpoint", False)))
        with open_dict(cfg):
            cfg.init_from = parent["path"]
            cfg.init_from_key = parent["config_key"]
            if cfg.data.get("mix_synthetic") and not cfg.data.get("rehearse"):
                from .data.rehearsal import parent_rehearsal  # rehearse what the parent learnt

                cfg.data.rehearse = parent_rehearsal(parent["checkpoint"], f"init_from={cfg.init_from}")
    keys, resumable = config_keys(cfg), config_keys(cfg, resumable=True)  # (key, older keys)
    key = keys[0]
    datamodule = data_module(cfg)
    data_fingerprint = datamodule.fingerprint()  # without building anything
    done = finished_metrics(run_dir, keys, data_fingerprint)
    if done is not None:
        log.info("skipping: %s exists for this config (delete it to run again)",
                 run_dir / "metrics.json")
        return {**done, "skipped": True}
    if cfg.data.get("val_split") == "none":
        without_validation(cfg)
    elif cfg.model.get("gate_data") == "val":  # validation would score the gate's own data
        log.info("model.gate_data=val: the gate trains on the validation set, so nothing "
                 "validates it")
        without_validation(cfg)
    L.seed_everything(cfg.seed, workers=True)
    model_kwargs = {k: v for k, v in OmegaConf.to_container(cfg.model, resolve=True).items()
                    if k != "name"}
    in_channels = len(CHANNELS.get(cfg.data.modality, [0]))
    trust = bool(cfg.get("trust_checkpoint", False))
    for spec in (model_kwargs.get("members") or {}).values():  # members must match fold and data
        spec.update(fold=int(cfg.fold), data_fingerprint=data_fingerprint, trust=trust)
    net = create(cfg.model.name, in_channels=in_channels, num_classes=len(CATEGORIES),
                 **model_kwargs)
    if parent is not None:
        from .models.parents import load_parent

        load_parent(net, parent, cfg.model.name, model_kwargs.get("width"), in_channels)
        log.info("starting from %s (its key %s)", parent["path"], parent["config_key"])
    perf = cfg.get("perf") or {}
    if use_channels_last(net, perf.get("channels_last", "auto")):
        net = net.to(memory_format=torch.channels_last)
        datamodule.channels_last = True
    if perf.get("compile"):
        net = torch.compile(net)  # Grad-CAM unwraps it (``_orig_mod``)
    module = PlaceClassifier(net, **cfg.optim, class_names=list(CATEGORIES),
                             model_name=cfg.model.name, modality=cfg.data.modality,
                             in_channels=in_channels, model_kwargs=model_kwargs,
                             fold=int(cfg.fold), data_fingerprint=data_fingerprint,
                             input_sensor=asdict(datamodule.sensor),
                             input_intensity_scale=datamodule.reading["intensity_scale"],
                             input_reflectance=datamodule.reflectance, freeze=cfg.get("freeze"))
    # what metrics.json needs always runs; Grad-CAM, rotation and the rest come from the config
    callbacks = [ConfusionMatrix(), GateWeights(), FitStart(), PreviousCheckpoint(resumable[0]),
                 BatchNormWarmStart(), EpochLines(),  # not in the config: a run's key is unchanged
                 *averaging(cfg.optim.get("average_from")),  # optim's: it keys the run
                 *(instantiate(c) for c in (cfg.get("callbacks") or {}).values() if c)]
    loggers = [instantiate(c) for c in (cfg.get("logger") or {}).values() if c]
    trainer = instantiate(cfg.trainer, callbacks=callbacks, logger=loggers or False)

    start = time.time()
    best = best_val_loss = None
    gate = None
    if any(p.requires_grad for p in net.parameters()):
        fit_data = datamodule
        if getattr(net, "gate_data", None):  # the gate trains on its members' outputs
            gate = gate_training_data(cfg, net, datamodule, model_kwargs["members"], trainer)
            fit_data = gate
        resume = resume_checkpoint(run_dir, trust, resumable)
        if resume:
            log.info("resuming from %s", resume)
        with safe_loading():  # Lightning's own load: the weights-only unpickler too
            trainer.fit(module, datamodule=fit_data, ckpt_path=resume, weights_only=not trust)
        ranked = next((cb for cb in trainer.checkpoint_callbacks if cb.monitor), None)  # best.ckpt's
        best = (ranked.best_model_path or None) if ranked else None
        if ranked and str(ranked.monitor).startswith("val/"):
            best_val_loss = ranked.best_model_score
    else:  # softmax average: nothing to train, evaluate the members' mean
        log.info("%s has no trainable parameters: testing only", cfg.model.name)
    tested = Path(best).name if best else "the model's weights after fit"
    if best and damaged_aside(Path(best), trust):
        tested = "the last epoch's weights (best.ckpt was damaged and moved aside)"
        log.warning("testing %s", tested)
        best = None
    # the figures' Grad-CAM data of an earlier run in this folder describe other weights:
    # the test writes its own (when callbacks.gradcam runs), or none is left
    if trainer.is_global_zero:
        (run_dir / "gradcam.json").unlink(missing_ok=True)
    with safe_loading(), stop_at_once(trainer):
        trainer.test(module, datamodule=datamodule, ckpt_path=best, weights_only=not trust)
    metrics = {
        "model": cfg.model.name,
        "modality": cfg.data.modality,
        "fold": int(cfg.fold),
        "total": float(trainer.callback_metrics["test/acc"]) * 100,
        "test_loss": float(trainer.callback_metrics["test/loss"]),
        **collect_reports(trainer),  # per_category, confusion, gate, rotation, start_epoch
        **({"gate": {**gate.info, **collect_reports(trainer).get("gate", {})}} if gate else {}),
        "n_test": datamodule.counts["test"],
        "n_train": datamodule.counts["train"],
        "n_val": datamodule.counts["val"],
        "epochs": int(trainer.current_epoch),
        "best_checkpoint": _within(best, run_dir),  # relative: a moved folder stays right
        "tested_weights": tested,
        "best_val_loss": None if best_val_loss is None else float(best_val_loss),
        "precision": str(trainer.precision),
        "data_fingerprint": data_fingerprint,
        "wall_s": round(time.time() - start, 2),
        "machine": machine(),  # wall_s is of this machine; fp32 figures can differ by CPU kind
        "config_key": key,
        "init_from": None if parent is None else {k: parent[k] for k in ("path", "config_key")},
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
        with run_lock(run_dir):
            metrics = train(cfg)
    except RunLocked as exc:  # the holder's files are left as they are: nothing is written
        if hc.mode == RunMode.MULTIRUN:
            log.warning("skipped: %s", exc)
            return None
        with user_errors(log):
            raise
    except BaseException as exc:
        if is_sigterm(exc):  # not a failure: the same command resumes the run
            write_status(run_dir, "stopped", signal="SIGTERM", overrides=list(hc.overrides.task))
            log.warning("stopped by SIGTERM: the same command resumes %s from its last "
                        "checkpoint", run_dir)
            raise SystemExit(EXIT_CODE) from None  # a sweep stops too: its process was told to
        if not isinstance(exc, Exception):  # KeyboardInterrupt, SystemExit: not the run's failure
            raise
        record_failure(run_dir, exc, list(hc.overrides.task))
        if hc.mode == RunMode.MULTIRUN:
            log.error("job failed: %s (see %s)", exc, run_dir / "error.txt")
            raise  # Hydra records the failure; the other jobs of the sweep still run
        if isinstance(exc, MPOError):  # a user-fixable problem: one line, no stack trace
            with user_errors(log):
                raise
        raise
    write_status(run_dir, "skipped" if metrics.get("skipped") else "completed",
                 overrides=list(hc.overrides.task), total=metrics["total"])
    key = cfg.get("optimized_metric")  # what a sweeper (Optuna) optimises; never the test set's
    if key and metrics.get(key) is None:
        raise ConfigError(f"optimized_metric={key}: metrics.json has no value for it")
    return metrics[key] if key else metrics["total"]


def main() -> None:
    sys.argv = [sys.argv[0], *expand_ranges(sys.argv[1:])]
    code = 0
    try:
        _hydra_main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    failed = summarize()
    sys.exit(code or (1 if failed else 0))


if __name__ == "__main__":
    main()
