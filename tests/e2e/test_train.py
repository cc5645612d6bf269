"""End-to-end runs of the real entry point (Hydra + Lightning) on the tiny synthetic MPO."""

import json

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.core.cli import expand_ranges
from tests.helpers import NO_TEST_FIGURES, run_train, tiny_config

pytestmark = pytest.mark.e2e


def test_rewrite_ranges():
    assert expand_ranges(["fold=0..9", "model=vgg", "seed=-1..1", "a.b=3..3"]) == [
        "fold=range(0,10)", "model=vgg", "seed=range(-1,2)", "a.b=range(3,4)"]


def test_single_run_writes_metrics_checkpoints_and_events(cache_dir, tmp_path):
    r = run_train("fold=3", "data.modality=reflectance", cache_dir=cache_dir, output_root=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    run = tmp_path / "default" / "vgg" / "reflectance" / "fold=3"
    m = json.loads((run / "metrics.json").read_text())
    assert (m["model"], m["modality"], m["fold"], m["n_test"]) == ("vgg", "reflectance", 3, 24)
    assert 0 <= m["total"] <= 100 and set(m["per_category"]) == set(CATEGORIES)
    assert m["epochs"] >= 1 and m["wall_s"] > 0 and m["config"]["model"]["width"] == 0.125
    import torch

    # the machine its wall time is of (fp32 figures differ between CPUs)
    assert m["machine"]["isa"] == torch.backends.cpu.get_cpu_capability()
    assert m["machine"]["threads"] >= 1 and m["machine"]["torch"] == torch.__version__
    assert sum(map(sum, m["confusion"])) == 24
    # the confusion matrix and the total agree
    assert m["total"] == pytest.approx(100 * sum(m["confusion"][i][i] for i in range(6)) / 24)
    assert (run / "checkpoints" / "best.ckpt").is_file() and (run / "checkpoints" / "last.ckpt").is_file()

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = list(run.rglob("events.out.tfevents.*"))
    assert events
    acc = EventAccumulator(str(events[0].parent))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"train/loss_epoch", "val/loss", "val/acc", "test/acc"} <= tags
    acc = EventAccumulator(str(events[0].parent), size_guidance={"images": 0})
    acc.Reload()
    images = " ".join(acc.Tags()["images"])
    assert "gradcam" in images and "confusion" in images and "rotation" in images
    figures = {p.name for p in (run / "figures").iterdir()}
    assert {"confusion.png", "gradcam_average.npy", "test_gradcam_average.png",
            "test_gradcam_examples.png", "test_gradcam_rotation.png", "rotation.png"} <= figures
    avg = np.load(run / "figures" / "gradcam_average.npy")
    assert avg.shape == (6, 32, 384) and 0 <= avg.min() and avg.max() <= 1
    signed = np.load(run / "figures" / "gradcam_average_signed.npy")
    summary = json.loads((run / "figures" / "test_gradcam_average.json").read_text())
    for c, entry in enumerate(summary.values()):  # a vanished average is explained, not drawn blank
        assert np.allclose(avg[c], 0, atol=1e-6) == (not entry["correct"] or entry["relu_max"][""] <= 1e-3)
        if entry["correct"] and entry["relu_max"][""] <= 1e-3:
            assert entry["signed_positive_share"][""] == 0 and signed[c].max() <= 1e-6
    rotation = (run / "rotation.csv").read_text().splitlines()
    assert rotation[0] == "angle_deg,accuracy" and len(rotation) == 1 + 13  # 0..360 by 30
    assert m["confusion"] and len(m["rotation"]["angle"]) == 13


def test_explain_and_predict(cache_dir, tmp_path, real_panorama):
    import csv
    import subprocess
    import sys

    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.data.synthetic.generate import write_pcd
    from mpo_lightning.data.synthetic.simulator import simulate_scan
    from mpo_lightning.explain import explain
    from mpo_lightning.export import main as export_main
    from mpo_lightning.predict import predict
    from mpo_lightning.train import train

    # in this process (no interpreter start per tool): the command lines' exit codes are the
    # last check's and test_integrity's
    train(tiny_config(*NO_TEST_FIGURES, cache_dir=cache_dir, output_root=tmp_path))  # explain draws its own
    ckpt = tmp_path / "default" / "vgg" / "depth" / "fold=0" / "checkpoints" / "best.ckpt"
    out = tmp_path / "real.png"
    result = explain([f"ckpt={ckpt}", f"input={real_panorama}", f"out={out}"])
    assert out.stat().st_size > 1000 and result["predicted"] in CATEGORIES
    assert sum(result["probabilities"].values()) == pytest.approx(1, abs=1e-5)

    scans = tmp_path / "scans"
    scans.mkdir()
    for i, c in enumerate(CATEGORIES):
        write_pcd(scans / f"{c}.pcd", simulate_scan(c, 0, i))
    csv_path = tmp_path / "pred.csv"
    predict([f"ckpt={ckpt}", f"input={scans}", f"out={csv_path}", "batch_size=4"])
    rows = csv_path.read_text().splitlines()
    assert len(rows) == 7 and rows[0].startswith("file,category,confidence,ood,p_coast")
    # the same through the exported ONNX model (fp32 on both sides)
    onnx_path = tmp_path / "model.onnx"
    assert export_main([f"ckpt={ckpt}", f"out={onnx_path}"]) == 0 and onnx_path.is_file()
    fp32, via_onnx = tmp_path / "fp32.csv", tmp_path / "onnx.csv"
    for model, out_csv, extra in ((ckpt, fp32, ["precision=32"]), (onnx_path, via_onnx, [])):
        predict([f"ckpt={model}", f"input={scans}", f"out={out_csv}", *extra])
    a, b = (list(csv.DictReader(open(f))) for f in (fp32, via_onnx))
    assert [x["category"] for x in a] == [x["category"] for x in b]
    assert max(abs(float(x[k]) - float(y[k])) for x, y in zip(a, b) for k in x if k.startswith("p_")) < 1e-4
    with pytest.raises(ConfigError, match="Grad-CAM takes gradients"):
        explain([f"ckpt={onnx_path}", f"input={real_panorama}", f"out={out}"])
    r = subprocess.run([sys.executable, "-m", "mpo_lightning.predict", f"ckpt={ckpt}",
                        f"input={tmp_path}/nothing*.pcd", f"out={csv_path}"], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "no scan files found" in r.stderr and "Traceback" not in r.stderr


def test_without_validation_the_last_epoch_is_tested(cache_dir, tmp_path):
    import torch

    from mpo_lightning.train import train

    train(tiny_config("fold=2", "data.val_split=none", "trainer.max_epochs=2", *NO_TEST_FIGURES,
                      cache_dir=cache_dir, output_root=tmp_path))
    run = tmp_path / "default" / "vgg" / "depth" / "fold=2"
    m = json.loads((run / "metrics.json").read_text())
    assert m["n_val"] == 0 and m["n_train"] == 9 * m["n_test"]  # all nine other sets
    assert m["epochs"] == 2 and m["best_val_loss"] is None
    best = torch.load(run / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=False)
    assert best["epoch"] == 1 and m["best_checkpoint"].endswith("best.ckpt")  # the last epoch's

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(next(run.rglob("events.out.tfevents.*")).parent))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert "test/acc" in tags and not any(t.startswith("val/") for t in tags)


def test_multirun_folds(cache_dir, tmp_path):
    # channels_last forced on (auto leaves it off at this width): HCC's circular padding,
    # Grad-CAM and the rotation callback all run on that layout too.
    r = run_train("fold=0..1", "model=vgg_hcc", "perf.channels_last=true", cache_dir=cache_dir,
                  output_root=tmp_path, multirun=True)
    assert r.returncode == 0, r.stderr[-3000:]
    folds = sorted(json.loads(p.read_text())["fold"]
                   for p in (tmp_path / "default" / "vgg_hcc" / "depth").glob("fold=*/metrics.json"))
    assert folds == [0, 1]


def test_unknown_model_is_one_clear_line(cache_dir, tmp_path):
    r = run_train("model=nope", cache_dir=cache_dir, output_root=tmp_path)
    assert r.returncode != 0
    assert "nope" in r.stderr and "Traceback" not in r.stderr
    assert not list(tmp_path.rglob("metrics.json"))


def test_unknown_model_name_key(cache_dir, tmp_path):
    r = run_train("model.name=vgg99", cache_dir=cache_dir, output_root=tmp_path)
    assert r.returncode == 2
    assert "model='vgg99' does not exist" in r.stderr + r.stdout
    assert "Traceback" not in r.stderr


def test_bad_dataset_root_names_the_folder(cache_dir, tmp_path):
    root = tmp_path / "mpo"
    (root / "coast" / "set01").mkdir(parents=True)
    (root / "coast" / "set01" / "scan0.bin").write_bytes(b"\0" * 32)
    r = run_train("data=mpo_sparse", f"data.root={root}", cache_dir=cache_dir, output_root=tmp_path)
    assert r.returncode == 2
    assert "'forest' is missing" in r.stderr + r.stdout and "Traceback" not in r.stderr
    assert not list(tmp_path.rglob("metrics.json")) and not list(cache_dir.glob("mpo-*"))


def test_help_documents_ranges(cache_dir, tmp_path):
    r = run_train("--help", cache_dir=cache_dir, output_root=tmp_path)
    assert r.returncode == 0 and "range(a,b+1)" in r.stdout


def test_configs_found_from_any_directory(tmp_path):
    # the package carries its configs: the entry point composes them outside the repository
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "mpo_lightning.train", "--cfg", "job",
                        "model=vgg_hcc_rwmp"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "name: vgg_hcc_rwmp" in r.stdout and "patience: 10" in r.stdout


def test_channels_last_auto_follows_the_narrowest_conv():
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.core.hardware import use_channels_last
    from mpo_lightning.models import create

    assert use_channels_last(create("vgg"), "auto") and use_channels_last(create("resnet20"), "auto")
    assert not use_channels_last(create("vgg", width=0.125), "auto")  # 8 filters: slower
    assert use_channels_last(create("vgg", width=0.125), True)
    with pytest.raises(ConfigError, match="perf.channels_last"):
        use_channels_last(create("vgg"), "sometimes")


def test_a_models_profile_entry_keys_only_that_models_runs():
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.resume import config_key

    def key(model, *extra):
        return config_key(compose_train(["experiment=quick", f"model={model}", *extra]))

    longer = "epochs_by_model.resnet20=24"
    assert key("vgg") == key("vgg", longer)  # finished vgg runs stay finished
    assert key("resnet20") != key("resnet20", longer)
    assert key("vgg") != key("vgg", "trainer.max_epochs=9")


def test_a_runs_key_is_the_same_wherever_its_folder_lies(tmp_path):
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.resume import config_key

    def cfg(root, *extra):
        return compose_train(["experiment=quick", f"paths.output_root={root}", *extra])

    here, moved = cfg(tmp_path / "a"), cfg(tmp_path / "b" / "c")
    assert moved.trainer.default_root_dir != here.trainer.default_root_dir  # paths follow the root
    assert config_key(here) == config_key(moved) != config_key(cfg(tmp_path, "model=vgg_hcc"))
    assert config_key(here, resumable=True) == config_key(moved, resumable=True)
    assert config_key(here, legacy=True) != config_key(moved, legacy=True)  # why it changed


def test_cosine_schedule_anneals_per_step_and_keys_its_length(cache_dir, tmp_path):
    import torch
    from omegaconf import OmegaConf

    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.runs.resume import config_key
    from mpo_lightning.train import train

    cfg = tiny_config("optim.schedule=cosine", "optim.lr=0.05", "trainer.max_epochs=2",
                      *NO_TEST_FIGURES, "~callbacks.early_stopping",
                      cache_dir=cache_dir, output_root=tmp_path)
    train(cfg)
    last = torch.load(next(tmp_path.rglob("last.ckpt")), map_location="cpu", weights_only=False)
    step = last["global_step"]
    assert step >= 2 and last["epoch"] == 1  # saved at the end of the second (0-based) epoch
    lr = last["optimizer_states"][0]["param_groups"][0]["lr"]
    assert lr == pytest.approx(0.0, abs=1e-9)  # cos(pi): annealed to 0 at the last step
    assert last["lr_schedulers"][0]["last_epoch"] == step
    # the default key is the key from before optim.schedule existed; a cosine is keyed by its length
    constant = tiny_config(cache_dir=cache_dir, output_root=tmp_path)
    bare = OmegaConf.create(OmegaConf.to_container(constant))
    del bare.optim["schedule"]
    assert config_key(constant) == config_key(bare) != config_key(cfg)
    longer = tiny_config("optim.schedule=cosine", "optim.lr=0.05", "trainer.max_epochs=3",
                         *NO_TEST_FIGURES, "~callbacks.early_stopping",
                         cache_dir=cache_dir, output_root=tmp_path)
    assert config_key(cfg, resumable=True) != config_key(longer, resumable=True)
    constant3 = tiny_config("trainer.max_epochs=3", cache_dir=cache_dir, output_root=tmp_path)
    assert config_key(constant, resumable=True) == config_key(constant3, resumable=True)
    with pytest.raises(ConfigError, match="optim.schedule='step'"):
        train(tiny_config("optim.schedule=step", cache_dir=cache_dir, output_root=tmp_path))
