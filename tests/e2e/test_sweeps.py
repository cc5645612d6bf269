"""Sweeps beyond the basic launcher: Optuna's search over one fold, and the submitit path that
SLURM users take (``submitit_local``: each job its own process, as on a cluster)."""

import json

import pytest

from tests.helpers import NO_TEST_FIGURES, run_train

pytestmark = pytest.mark.e2e


def test_optuna_search_runs_its_trials_and_reports_the_best(cache_dir, tmp_path):
    r = run_train("hparams_search=optuna", "fold=0", "hydra.sweeper.n_trials=2", *NO_TEST_FIGURES,
                  cache_dir=cache_dir, output_root=tmp_path, multirun=True)
    assert r.returncode == 0, r.stderr[-3000:]
    out = r.stdout + r.stderr
    assert "Best parameters:" in out and "Best value:" in out
    trials = sorted(tmp_path.glob("default/vgg/depth/fold=0/trial=*/metrics.json"))
    assert len(trials) == 2  # each trial its own run
    losses = [json.loads(p.read_text())["best_val_loss"] for p in trials]
    best = float(out.split("Best value:")[1].split()[0])
    assert best == pytest.approx(min(losses), rel=1e-5)  # validation loss, not test accuracy
    assert "sweep: run 2 of ? done" in out


def test_submitit_local_runs_each_job_in_its_own_process(cache_dir, tmp_path):
    r = run_train("fold=0,99", "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10",
                  *NO_TEST_FIGURES, cache_dir=cache_dir,
                  output_root=tmp_path, multirun=True, timeout=400)
    out = r.stdout + r.stderr
    assert r.returncode != 0, out[-3000:]  # fold 99 fails, as with the basic launcher
    runs = tmp_path / "default" / "vgg" / "depth"
    assert json.loads((runs / "fold=0" / "metrics.json").read_text())["n_test"] == 24
    assert "fold=99" in (runs / "fold=99" / "error.txt").read_text()
    assert "1 completed, 0 skipped, 1 failed" in out and "FAILED" in out
    # submitit's own job folders: one process per job
    assert len(list((tmp_path / "default" / ".submitit").glob("*/*_result.pkl"))) == 2
