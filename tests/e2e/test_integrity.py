"""Checkpoints that are not to be trusted or are damaged: refused with one line, or recovered
from without losing what was good."""

import fractions
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from mpo_lightning.core.errors import CheckpointError
from mpo_lightning.models.checkpoints import load_checkpoint_model, read_checkpoint
from tests.helpers import FIXTURES, NO_TEST_FIGURES, REPO, tiny_config

FIXTURE = FIXTURES / "vgg_w0.0625_e9bf703.ckpt"


class _Payload:
    """Unpickling this runs a command, as a shared checkpoint could."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        import os

        return os.system, (f"touch {self.marker}",)


@pytest.mark.parametrize("command", ["predict", "explain", "export"])
def test_a_checkpoint_whose_pickle_runs_code_is_refused_before_it_runs(tmp_path, command, real_panorama):
    marker = tmp_path / "it_ran"
    ckpt = torch.load(FIXTURE, map_location="cpu", weights_only=False)
    ckpt["callbacks"] = {"x": _Payload(marker)}
    bad = tmp_path / "shared.ckpt"
    torch.save(ckpt, bad)
    out = {"predict": "p.csv", "explain": "e.png", "export": "m.onnx"}[command]
    args = [f"ckpt={bad}", f"out={tmp_path / out}"]
    args += [] if command == "export" else [f"input={real_panorama}"]
    r = subprocess.run([sys.executable, "-m", f"mpo_lightning.{command}", *args],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and not marker.exists() and not (tmp_path / out).exists()
    err = r.stderr.strip().splitlines()[-1]
    assert "shared.ckpt: refused: loading it needs" in err and "system" in err
    assert "trust_checkpoint=true" in err and "Traceback" not in r.stderr


def test_trust_checkpoint_loads_what_the_safe_unpickler_refuses(tmp_path):
    ckpt = torch.load(FIXTURE, map_location="cpu", weights_only=False)
    ckpt["extra"] = fractions.Fraction(1, 3)  # harmless, but not one of our types
    path = tmp_path / "extra.ckpt"
    torch.save(ckpt, path)
    with pytest.raises(CheckpointError, match=r"extra.ckpt: refused: loading it needs fractions.Fraction"):
        load_checkpoint_model(path)
    net, hp = load_checkpoint_model(path, trust=True)
    assert hp["model_name"] == "vgg"
    net, hp = load_checkpoint_model(FIXTURE)  # our own checkpoints load safely
    assert hp["model_name"] == "vgg"


def test_damaged_and_foreign_checkpoints_are_one_line(tmp_path):
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(FIXTURE.read_bytes()[: FIXTURE.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="cut.ckpt: damaged checkpoint, cannot be read"):
        read_checkpoint(cut)
    foreign = tmp_path / "foreign.ckpt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match="foreign.ckpt: not a mpo_lightning checkpoint "
                                              r"\(no 'hyper_parameters' in it\)"):
        load_checkpoint_model(foreign)


def _train_tiny(*overrides, cache_dir, output_root):
    """A tiny run in this process (``train``, what the entry point runs): the tests below are
    about what a run finds in its folder, not about the command line."""
    from mpo_lightning.train import train

    return train(tiny_config(*overrides, *NO_TEST_FIGURES, cache_dir=cache_dir,
                             output_root=output_root))


@pytest.mark.e2e
def test_a_damaged_last_ckpt_resumes_from_the_previous_epoch(cache_dir, tmp_path, caplog):
    args = ["callbacks.early_stopping.patience=100"]
    _train_tiny("trainer.max_epochs=2", *args, cache_dir=cache_dir, output_root=tmp_path)
    run = tmp_path / "default" / "vgg" / "depth" / "fold=0"
    last, previous = run / "checkpoints" / "last.ckpt", run / "checkpoints" / "last-previous.ckpt"
    assert read_checkpoint(previous)["epoch"] == 0 and read_checkpoint(last)["epoch"] == 1
    last.write_bytes(last.read_bytes()[:4096])  # a copy cut short
    (run / "metrics.json").unlink()
    with caplog.at_level("WARNING"):
        _train_tiny("trainer.max_epochs=3", *args, cache_dir=cache_dir, output_root=tmp_path)
    assert "last.ckpt: damaged checkpoint" in caplog.text and "moved aside" in caplog.text
    assert len(list(last.parent.glob("last.ckpt.corrupt-*"))) == 1
    m = json.loads((run / "metrics.json").read_text())
    assert m["start_epoch"] == 1 and m["epochs"] == 3  # from epoch 0's checkpoint, not from 0


@pytest.mark.e2e
def test_a_run_of_other_settings_left_in_the_folder_is_set_aside_not_resumed(cache_dir, tmp_path, caplog):
    run = tmp_path / "default" / "vgg" / "depth" / "fold=0"
    # killed after its first epoch: a last.ckpt and no metrics.json
    _train_tiny(cache_dir=cache_dir, output_root=tmp_path)
    (run / "metrics.json").unlink()
    # the same folder with filters x 0.25: its weights do not fit that checkpoint
    with caplog.at_level("WARNING"):
        _train_tiny("model_width=0.25", cache_dir=cache_dir, output_root=tmp_path)
    assert "is of other settings" in caplog.text and "the fold starts over" in caplog.text
    assert len(list(run.glob("checkpoints.other-*/best.ckpt"))) == 1  # kept, not overwritten
    assert json.loads((run / "metrics.json").read_text())["start_epoch"] == 0


@pytest.mark.e2e
def test_a_sigterm_in_fit_or_test_stops_at_once_and_the_same_command_resumes(cache_dir, tmp_path, caplog):
    # Lightning stops fit after the step, but alone it lets a test run to its end (a quick
    # run's rotation sweep: minutes); here the signal comes in fit's first step, then in the
    # test's last batch, where Lightning never checks
    from tests.helpers import run_train

    repo = REPO
    run, steps = tmp_path / "default" / "vgg" / "depth" / "fold=0", tmp_path / "steps.json"
    for hook in ("on_train_batch_start", "on_test_batch_start"):
        proc = run_train("+callbacks.stop._target_=tests.helpers.SigtermAt",
                         f"+callbacks.stop.hook={hook}", f"+callbacks.stop.record={steps}",
                         *NO_TEST_FIGURES, cache_dir=cache_dir, output_root=tmp_path,
                         env={"PYTHONPATH": str(repo)})
        assert proc.returncode == 143, proc.stderr[-2000:]
        assert "stopped by SIGTERM: the same command resumes" in proc.stdout + proc.stderr
        status = json.loads((run / "status.json").read_text())
        assert status["status"] == "stopped" and not (run / "metrics.json").exists()
        assert not (run / "error.txt").exists()  # not a failure
        if hook == "on_train_batch_start":  # after that step, not at the epoch's end
            assert json.loads(steps.read_text())["steps"] <= 1
            assert not (run / "checkpoints" / "last.ckpt").exists()
    with caplog.at_level("INFO"):
        m = _train_tiny(cache_dir=cache_dir, output_root=tmp_path)
    assert "resuming from" in caplog.text and m["start_epoch"] == m["epochs"] > 0  # tested only


@pytest.mark.e2e
def test_a_damaged_best_ckpt_at_test_time_says_which_weights_it_tested(cache_dir, tmp_path):
    from mpo_lightning.runs.resume import damaged_aside

    best = tmp_path / "best.ckpt"
    best.write_bytes(FIXTURE.read_bytes()[:1000])
    assert damaged_aside(best) and not best.exists() and list(tmp_path.glob("best.ckpt.corrupt-*"))
    good = tmp_path / "good.ckpt"
    good.write_bytes(FIXTURE.read_bytes())
    assert not damaged_aside(good) and good.exists()


@pytest.mark.e2e
def test_a_second_run_on_a_locked_folder_exits_at_once_naming_the_holder(cache_dir, tmp_path):
    import time

    from tests.helpers import TINY

    args = [sys.executable, "-m", "mpo_lightning.train", *TINY, "trainer.max_epochs=6",
            "callbacks.early_stopping.patience=100", *NO_TEST_FIGURES,
            f"paths.cache_dir={cache_dir}", f"paths.output_root={tmp_path}"]
    run = tmp_path / "default" / "vgg" / "depth" / "fold=0"
    first = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 120
        while not (run / "checkpoints" / "last.ckpt").exists() and time.time() < deadline:
            time.sleep(0.05)
        assert first.poll() is None, "the first run ended before the test could race it"
        started = time.time()
        second = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and time.time() - started < 60
        assert f"another process (pid {first.pid}) is running this run" in second.stdout + second.stderr
        assert not (run / "error.txt").exists()  # nothing of the first run's was touched
        # in a sweep the locked job is skipped and the sweep goes on
        sweep = subprocess.run([*args[:3], "-m", *args[3:]], cwd=tmp_path, capture_output=True,
                               text=True, timeout=120)
        assert "skipped:" in sweep.stdout + sweep.stderr and "pid" in sweep.stdout + sweep.stderr
    finally:
        first.wait(timeout=300)
    assert first.returncode == 0
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["epochs"] == 6 and metrics["start_epoch"] == 0
    # the lock of a finished run is free: a rerun (in this process) takes it and is skipped as done
    from mpo_lightning.runs.lock import run_lock
    from mpo_lightning.train import train

    with run_lock(run):
        again = train(tiny_config("trainer.max_epochs=6", "callbacks.early_stopping.patience=100",
                                  *NO_TEST_FIGURES, cache_dir=cache_dir, output_root=tmp_path))
    assert again["skipped"] and again["total"] == metrics["total"]


@pytest.mark.parametrize("damage", ["truncated", "bit_flip"])
def test_a_damaged_cache_is_moved_aside_and_rebuilt(cache_dir, tmp_path, caplog, damage):
    import shutil

    import numpy as np

    from mpo_lightning.core.errors import DatasetError
    from mpo_lightning.data import build_synthetic, load_cache
    from mpo_lightning.data import cache as cache_module

    # the session's tiny cache, copied (what build_synthetic would write: one build saved)
    path = Path(shutil.copytree(cache_dir / "synthetic-tiny-seed0", tmp_path / "tiny"))
    good = np.load(path / "panoramas.npy").copy()
    meta = json.loads((path / "meta.json").read_text())
    assert meta["content"]["bytes"] == (path / "panoramas.npy").stat().st_size
    data = bytearray((path / "panoramas.npy").read_bytes())
    if damage == "truncated":
        data = data[: len(data) // 2]
    else:
        data[len(data) // 2] ^= 0x10  # one bit, which NumPy reads back without a complaint
    (path / "panoramas.npy").write_bytes(bytes(data))
    cache_module._VERIFIED.clear()  # a new process: the checksum is checked on first load
    with pytest.raises(DatasetError, match=r"tiny: panoramas.npy (holds|does not match)"):
        load_cache(path)
    with caplog.at_level("WARNING"):
        again = build_synthetic(tmp_path / "tiny", "tiny", workers=1)
    assert "moved aside" in caplog.text and "rebuilt from its source" in caplog.text
    assert len(list(tmp_path.glob("tiny.corrupt-*"))) == 1
    np.testing.assert_array_equal(load_cache(again).panoramas, good)


def test_a_cache_built_in_a_parallel_launchers_worker_is_the_one_built_here(cache_dir, tmp_path):
    # hydra/launcher=parallel runs each job in a joblib (loky) worker; a build's own pool there
    # once died at start (its children were told to use the 'loky' start method): every run of
    # a fresh machine's sweep failed with BrokenProcessPool
    import numpy as np
    from joblib import Parallel, delayed

    from mpo_lightning.data import build_synthetic, load_cache

    [path] = Parallel(n_jobs=2, backend="loky")(
        [delayed(build_synthetic)(tmp_path / "tiny", "tiny", workers=2)])
    np.testing.assert_array_equal(load_cache(Path(path)).panoramas,
                                  load_cache(cache_dir / "synthetic-tiny-seed0").panoramas)


def _small_tree(root: Path, n_sets: int = 2, n_scans: int = 4) -> Path:
    from mpo_lightning import CATEGORIES
    from mpo_lightning.data.synthetic.generate import write_pcd
    from mpo_lightning.data.synthetic.simulator import simulate_scan

    for c in CATEGORIES:
        for s in range(n_sets):
            (root / c / f"set{s}").mkdir(parents=True)
            for i in range(n_scans):
                write_pcd(root / c / f"set{s}" / f"{i:03d}.pcd", simulate_scan(c, s, i))
    return root


# Each job of the killed ingest sleeps, so that the test can kill it between two chunks.
_SLOW_INGEST = """
import sys, time
from mpo_lightning.data import ingestion
real = ingestion._ingest_job
def slow(*job):
    result = real(*job)
    time.sleep(0.5)
    return result
ingestion._ingest_job = slow
ingestion.ingest(sys.argv[1], sys.argv[2], workers=1, chunk_scans=4)
"""


def test_an_ingest_killed_half_way_continues_to_the_cache_an_uninterrupted_one_gives(tmp_path, caplog):
    import os
    import signal
    import time

    from mpo_lightning.data import ingest
    from mpo_lightning.data.building import partial_dir

    root = _small_tree(tmp_path / "scans")  # 48 scans: 12 chunks of 4
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_INGEST, str(root), str(killed)])
    deadline = time.time() + 120
    while len(list(partial_dir(killed).glob("*.json"))) < 4 and time.time() < deadline:
        assert proc.poll() is None, "the ingest ended before it could be killed"
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(list(partial_dir(killed).glob("0*.json")))
    assert not killed.exists() and 3 <= kept < 12  # no cache yet, finished chunks kept
    with caplog.at_level("INFO"):
        resumed = ingest(root, killed, workers=1, chunk_scans=4)
    assert f"resuming an interrupted build: {kept} of 12 chunks" in caplog.text
    assert not partial_dir(killed).exists()
    whole = ingest(root, tmp_path / "whole", workers=1, chunk_scans=4)
    for name in ("panoramas.npy", "index.csv", "meta.json"):
        assert (resumed / name).read_bytes() == (whole / name).read_bytes(), name


def test_a_build_that_does_not_fit_on_the_disk_is_refused_before_any_work(tmp_path, monkeypatch):
    import shutil

    from mpo_lightning.core.errors import DatasetError
    from mpo_lightning.data import build_synthetic, building

    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(building.shutil, "disk_usage", lambda p: usage._replace(free=1_000_000))
    # the chunks and the cache: twice the panoramas
    with pytest.raises(DatasetError, match=r"tiny: building this cache needs \d+ MB on .*, which "
                                           r"has 1 MB free .*data.cache_dir"):
        build_synthetic(tmp_path / "tiny", "tiny", workers=1)
    assert not (tmp_path / "tiny").exists() and not (tmp_path / "tiny.partial").exists()


def test_a_damaged_cache_whose_scans_are_gone_names_the_command_that_rebuilds_it(tmp_path):
    import shutil

    from mpo_lightning.data import load_cache
    from mpo_lightning.data.datamodule import MPODataModule

    root = _small_tree(tmp_path / "scans", n_sets=1, n_scans=2)
    dm = MPODataModule(source="scans", root=str(root), cache_dir=str(tmp_path / "cache"), workers=1,
                       fold=0, val_split="fraction")
    dm.prepare_data()
    cache = dm.cache_path
    shutil.rmtree(root)
    # intact: used as it is, with the fingerprint it was built with
    gone = MPODataModule(source="scans", root=str(root), cache_dir=str(tmp_path / "cache"), fold=0,
                         val_split="fraction")
    gone.prepare_data()
    assert gone.cache_path == cache and gone.fingerprint() == dm.fingerprint()
    assert len(load_cache(cache).source) == 12
    # damaged: one line, exit code 2, naming the cache and the command
    data = (cache / "panoramas.npy").read_bytes()
    (cache / "panoramas.npy").write_bytes(data[: len(data) // 2])
    run = subprocess.run([sys.executable, "-m", "mpo_lightning.train", "data=mpo_sparse",
                          f"data.root={root}", f"paths.cache_dir={tmp_path / 'cache'}",
                          f"paths.output_root={tmp_path / 'out'}"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr[-2000:]
    line = [x for x in (run.stdout + run.stderr).splitlines() if "is gone" in x]
    assert len(line) == 1 and str(cache) in line[0] and "cut short" in line[0]
    assert f"python -m mpo_lightning.train data=mpo_sparse data.root={root}" in line[0]
    assert "Traceback" not in run.stdout + run.stderr


def test_an_atomic_write_leaves_no_temporary_file_and_the_mode_open_would_give(tmp_path, monkeypatch):
    import os

    from mpo_lightning.core.io import atomic_write_json

    before = os.umask(0o027)  # a lab's group-readable setting
    try:
        atomic_write_json(tmp_path / "m.json", {"total": 1.0})
    finally:
        os.umask(before)
    assert (tmp_path / "m.json").stat().st_mode & 0o777 == 0o640  # not mkstemp's private 0600
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]
    def full_disk(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full_disk)  # the write fails half way: the old file stays whole
    with pytest.raises(OSError, match="No space left"):
        atomic_write_json(tmp_path / "m.json", {"total": 2.0})
    assert (tmp_path / "m.json").read_text() == '{\n  "total": 1.0\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["m.json"]
