"""Killed runs, re-runs and failing sweep jobs lose nothing and say what happened."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.helpers import NO_TEST_FIGURES, TINY, run_train, tiny_config

pytestmark = pytest.mark.e2e
VOLATILE = {"wall_s", "best_checkpoint"}


def test_finished_run_is_skipped(cache_dir, tmp_path, caplog):
    # in this process (``train``, what the entry point runs): the skip is train's, not the CLI's
    from mpo_lightning.train import train

    def run(*overrides):
        return train(tiny_config(*overrides, *NO_TEST_FIGURES, cache_dir=cache_dir,
                                 output_root=tmp_path))

    assert not run().get("skipped")
    metrics = tmp_path / "default" / "vgg" / "depth" / "fold=0" / "metrics.json"
    stamp = metrics.stat().st_mtime_ns
    with caplog.at_level("INFO"):
        assert run()["skipped"]
    assert f"skipping: {metrics} exists for this config" in caplog.text
    assert metrics.stat().st_mtime_ns == stamp
    # a changed config is not "the same run": it trains again
    assert not run("optim.lr=0.001").get("skipped")
    assert json.loads(metrics.read_text())["config"]["optim"]["lr"] == 0.001
    # nor is the same config on other data (a simulator version, a scan folder that changed)
    m = json.loads(metrics.read_text())
    metrics.write_text(json.dumps({**m, "data_fingerprint": "another-simulator"}))
    assert not run("optim.lr=0.001").get("skipped")
    assert json.loads(metrics.read_text())["data_fingerprint"] == m["data_fingerprint"]


def test_same_seed_same_metrics(cache_dir, tmp_path):
    out = []
    for name in ("a", "b"):
        # the rotation sweep stays: its accuracies are among the metrics compared
        r = run_train("trainer.max_epochs=2", f"experiment_name={name}", "~callbacks.gradcam",
                      cache_dir=cache_dir, output_root=tmp_path)
        assert r.returncode == 0, r.stderr[-2000:]
        m = json.loads((tmp_path / name / "vgg" / "depth" / "fold=0" / "metrics.json").read_text())
        out.append({k: v for k, v in m.items() if k not in VOLATILE | {"config_key", "config"}})
    assert out[0] == out[1]  # test loss to the last bit, accuracies, confusion, epochs


def test_sweep_with_a_failing_job_keeps_the_others(cache_dir, tmp_path):
    r = run_train("fold=0,99,1", *NO_TEST_FIGURES, cache_dir=cache_dir, output_root=tmp_path, multirun=True)
    assert r.returncode != 0
    runs = tmp_path / "default" / "vgg" / "depth"
    assert (runs / "fold=0" / "metrics.json").is_file() and (runs / "fold=1" / "metrics.json").is_file()
    error = (runs / "fold=99" / "error.txt").read_text()
    assert "fold=99" in error and not (runs / "fold=99" / "metrics.json").exists()
    out = r.stdout + r.stderr
    assert "2 completed, 0 skipped, 1 failed" in out and "FAILED" in out and "fold=99" in out


def test_killed_run_resumes_from_last_checkpoint(cache_dir, tmp_path):
    args = [sys.executable, "-m", "mpo_lightning.train", *TINY,
            "trainer.max_epochs=4", "callbacks.early_stopping.patience=100", *NO_TEST_FIGURES,
            f"paths.cache_dir={cache_dir}", f"paths.output_root={tmp_path}"]
    run = tmp_path / "default" / "vgg" / "depth" / "fold=0"
    last = run / "checkpoints" / "last.ckpt"
    proc = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not last.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert last.exists() and not (run / "metrics.json").exists()
    import torch

    saved = torch.load(last, map_location="cpu", weights_only=False)
    r = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "resuming from" in r.stdout + r.stderr
    m = json.loads((run / "metrics.json").read_text())
    assert m["epochs"] == 4
    # Lightning restored the saved state: fit went on from the epoch after the saved one, with
    # its optimiser steps, not from 0 (a restart also ends at 4 epochs)
    assert m["start_epoch"] == saved["epoch"] + 1 and m["start_epoch"] > 0
    assert m["start_global_step"] == saved["global_step"] > 0
