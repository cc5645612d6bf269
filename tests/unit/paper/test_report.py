import json
import re
from pathlib import Path

import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.paper.tables import build, paper_results
from mpo_lightning.report import main
from tests.helpers import NO_TEST_FIGURES, run_train, untimed


def fake_runs(root, folds=range(10)):
    for model, modality in (("vgg", "depth"), ("vgg_hcc_rwmp", "reflectance"),
                            ("softmax_average", "both"), ("adaptive_fusion", "both"),
                            ("early_fusion", "both"), ("late_fusion", "both")):
        for k in folds:
            run = root / model / modality / f"fold={k}"
            run.mkdir(parents=True)
            per = {c: 80.0 + k for c in CATEGORIES}
            (run / "metrics.json").write_text(json.dumps(
                {"model": model, "modality": modality, "fold": k, "total": 80.0 + k,
                 "per_category": per}))


def test_paper_numbers_ship_with_the_package():
    paper = paper_results()
    assert paper[("multimodal", "depth+reflectance", "softmax_average")]["total"] == 97.87
    assert paper[("unimodal", "depth", "vgg")]["coast"] == 92.73


def test_deleted_fold_is_marked_missing(tmp_path):
    fake_runs(tmp_path)
    (tmp_path / "late_fusion" / "both" / "fold=3" / "metrics.json").unlink()
    rows = {r["approach"]: r for r in build(tmp_path, "table3")}
    assert rows["vgg"]["n_folds"] == 10 and rows["vgg"]["total"][0] == pytest.approx(84.5)
    late = rows["late_fusion"]
    assert late["n_folds"] == 9 and late["missing"] == [3]
    assert late["total"][0] == pytest.approx((sum(80 + k for k in range(10)) - 83) / 9)
    assert main([str(tmp_path), "--table", "table3"]) == 0
    md = (tmp_path / "table3.md").read_text()
    assert "9/10 (missing 3)" in md and "10/10" in md
    assert "97.19" in md  # the paper's late-fusion total beside ours
    csv_rows = (tmp_path / "table3.csv").read_text().splitlines()
    assert csv_rows[0].startswith("input,approach,category,mean,std,n_folds,missing_folds,paper,diff")
    assert any(r.startswith("depth+reflectance,late_fusion,total,") and ",9,3," in r for r in csv_rows)
    assert "\\begin{tabular}" in (tmp_path / "table3.tex").read_text()


def test_row_without_any_fold_says_missing(tmp_path):
    fake_runs(tmp_path, folds=[0, 1])
    for k in (0, 1):
        (tmp_path / "early_fusion" / "both" / f"fold={k}" / "metrics.json").unlink()
    rows = {r["approach"]: r for r in build(tmp_path, "table3", n_folds=2)}
    assert rows["early_fusion"]["total"] is None and rows["early_fusion"]["missing"] == [0, 1]


@pytest.mark.e2e
def test_two_job_sweep_through_joblib(cache_dir, tmp_path):
    r = run_train("fold=0,1", "hydra/launcher=parallel", "hydra.launcher.n_jobs=2", *NO_TEST_FIGURES,
                  cache_dir=cache_dir, output_root=tmp_path, multirun=True)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Joblib.Parallel(n_jobs=2" in r.stdout + r.stderr
    folds = sorted(json.loads(p.read_text())["fold"] for p in tmp_path.rglob("metrics.json"))
    assert folds == [0, 1]


def test_slurm_launcher_config_composes(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "mpo_lightning.train", "hydra/launcher=slurm",
                        "hydra.launcher.partition=gpu-long", "--cfg", "hydra", "-p",
                        "hydra.launcher"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "SlurmLauncher" in r.stdout and "partition: gpu-long" in r.stdout
    assert "gpus_per_node: 1" in r.stdout and "timeout_min: 240" in r.stdout


def test_svm_baselines_reach_the_unimodal_table(cache_dir, tmp_path):
    from mpo_lightning.paper import baselines

    written = baselines.run(tmp_path, "unimodal", [0], cache_dir / "synthetic-tiny-seed0")
    assert len(written) == 5  # LBP, GIST on two modalities + Spin-Image on depth
    for path in written:  # each baseline learns: chance is 16.7 %
        m = json.loads(path.read_text())
        assert m["total"] >= 50, (m["model"], m["modality"], m["total"])
    m = json.loads(written[0].read_text())
    assert m["n_test"] == 24 and set(m["best_params"]) == {"svc__C", "svc__gamma"}
    rows = {(r["input"], r["approach"]): r for r in build(tmp_path / "unimodal", "unimodal", 1)}
    assert rows[("depth", "spin_image_rbf_svm")]["n_folds"] == 1
    assert rows[("reflectance", "lbp_rbf_svm")]["paper"]["total"] == 86.19
    assert rows[("depth", "vgg")]["total"] is None  # not run here: shown as missing


def test_spin_image_is_a_normalised_histogram():
    import numpy as np

    from mpo_lightning.paper.baselines import gist_features, lbp_features, spin_image_features

    depth = np.random.default_rng(0).random((3, 32, 384)).astype(np.float32) * 0.3
    depth[:, -1] = 0
    spin = spin_image_features(depth)
    assert spin.shape == (3, 256) and np.allclose(spin.sum(1), 1)
    assert lbp_features(depth).shape == (3, 40)
    gist = gist_features(depth)
    assert gist.shape == (3, 24 * 16) and (gist >= 0).all()
    # GIST is circular along the azimuth: a rotation by a sector permutes the grid cells
    g2 = gist_features(np.roll(depth, 96, axis=-1)).reshape(3, 24, 4, 4)
    assert np.allclose(np.roll(gist.reshape(3, 24, 4, 4), 1, axis=-1), g2, rtol=1e-4, atol=1e-6)


def test_svm_baselines_on_an_ingested_cache(tmp_path):
    from mpo_lightning.data import ingest
    from mpo_lightning.paper import baselines
    from tests.unit.data.test_dataset_layout import make_tree

    root = make_tree(tmp_path / "scans", n_sets=3, n_scans=2)
    cache = ingest(root, tmp_path / "cache", workers=1)
    written = baselines.run(tmp_path / "out", "unimodal", [1], cache)
    m = json.loads(written[-1].read_text())
    assert (m["model"], m["modality"], m["fold"], m["n_test"]) == ("spin_image_rbf_svm", "depth", 1, 12)


def test_fold_range():
    from mpo_lightning.core.cli import parse_range
    assert parse_range("0..9") == list(range(10)) and parse_range("3") == [3]


@pytest.mark.e2e
@pytest.mark.xdist_group("table3")
def test_reproduce_plans_runs_and_tabulates_one_fold(table3_tiny, monkeypatch, capsys):
    """The driver end to end on one tiny fold: its plan, every sweep of the table in order
    (each a real ``train -m`` subprocess), the table from what they wrote; run again,
    everything is already done. The driver itself runs in this process (``table3_tiny``)."""
    from mpo_lightning import reproduce

    tmp_path, args = table3_tiny["root"], table3_tiny["args"]
    monkeypatch.chdir(tmp_path)
    assert table3_tiny["rc"] == 0, table3_tiny["out"][-3000:]
    out = table3_tiny["out"]
    assert "plan: table3 (quick profile), 5 sweeps, 7 runs over folds 0; 0 already done" in out
    assert "estimate: about" in out and "testing (the rotation sweep and Grad-CAM included)" in out
    assert re.search(r"^  adaptive_fusion +\d+ min \d+ s$", out, re.M)  # and per model
    md = (tmp_path / "table3_quick" / "table3.md").read_text()
    assert md.count("| 1/1 |") == 7 and "QUICK profile" in md and "SGD lr 0.01, cosine" in md
    split = args.index("--")
    assert reproduce.main([*args[:split], "--plan", *args[split:]]) == 0
    assert "7 runs over folds 0; 7 already done" in capsys.readouterr().out
    # the same runs planned in the other precision (trainer.precision defaults to what the
    # machine does fast): other settings, and the plan says how to count them
    theirs = json.loads(next((tmp_path / "table3_quick").rglob("metrics.json")).read_text())["precision"]
    other = "bf16-mixed" if theirs == "32-true" else "32-true"
    with monkeypatch.context() as m:
        m.setattr(reproduce, "estimate", untimed)
        assert reproduce.main([*args[:split], "--plan", *args[split:],
                               f"trainer.precision={other}"]) == 0
    out = capsys.readouterr().out
    assert "0 already done" in out and "7 runs hold a metrics.json of other settings" in out
    assert (f"those were trained in {theirs}, this plan trains in {other} (trainer.precision, by "
            f"default what this machine does fast); to count them: -- trainer.precision={theirs}") in out
    # run again in full: no sweep is started for runs that are all done, and the table is
    # written again from the same runs
    (tmp_path / "table3_quick" / "table3.md").unlink()
    assert reproduce.main(args) == 0
    again = capsys.readouterr().out
    assert "$ -m mpo_lightning.train" not in again and again.count("runs done, not started") == 5
    assert (tmp_path / "table3_quick" / "table3.md").read_text() == md
    # the uni-modal table shares two of these runs (vgg on depth, vgg_hcc_rwmp on
    # reflectance): planned as reused, not trained again, and once adopted they are its own
    uni = ["unimodal", *args[1:]]
    monkeypatch.setattr(reproduce, "estimate", untimed)  # the plan, not its timing
    assert reproduce.main([*uni[:split], "--plan", *uni[split:]]) == 0
    assert ("10 runs over folds 0; 0 already done, 2 finished in another table's folder "
            "(reused, not trained again)") in capsys.readouterr().out
    runs = reproduce.plan("unimodal", ["experiment=quick", "experiment_name=unimodal_quick",
                                       f"paths.output_root={tmp_path}", "data=synthetic"],
                          [0], args[split + 1:], ("table3_quick",))
    twins = [r for r in runs if r["twin"] is not None]
    assert sorted((r["cfg"].model.name, r["cfg"].data.modality) for r in twins) == [
        ("vgg", "depth"), ("vgg_hcc_rwmp", "reflectance")]
    reproduce.adopt_twin(twins[0])
    target = Path(twins[0]["cfg"].run_dir)
    again = reproduce.plan("unimodal", ["experiment=quick", "experiment_name=unimodal_quick",
                                        f"paths.output_root={tmp_path}", "data=synthetic"],
                           [0], args[split + 1:], ("table3_quick",))
    assert sum(r["done"] for r in again) == 1 and sum(r["twin"] is not None for r in again) == 1
    m = json.loads((target / "metrics.json").read_text())
    assert m["reused_from"] == str(twins[0]["twin"]) and not Path(m["best_checkpoint"]).is_absolute()
    assert (target / m["best_checkpoint"]).is_file()
    twin_m = json.loads((twins[0]["twin"] / "metrics.json").read_text())
    assert twin_m["config_key"] != m["config_key"] and "reused_from" not in twin_m  # not written through
    # only the checkpoints are shared; a log is appended to, a lock locks its inode
    linked = {f.relative_to(target) for f in target.rglob("*") if f.is_file() and f.stat().st_nlink > 1}
    assert linked and all(f.suffix == ".ckpt" for f in linked)
    assert not (target / ".run.lock").exists()


@pytest.mark.e2e  # a real entry point end to end, or trains
@pytest.mark.xdist_group("table3")
def test_a_member_without_its_checkpoint_is_trained_not_adopted(table3_tiny, tmp_path, monkeypatch,
                                                                 capsys):
    """The member fusions load their members' ``best.ckpt``. A finished twin without it (a
    ledger keeps no checkpoints) would be adopted and the fusions then fail: it is trained in
    the table's folder instead; one with it is adopted. A finished run of the table's own
    folder without it is named in the plan."""
    import shutil

    from mpo_lightning import reproduce
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.resume import config_key

    assert table3_tiny["rc"] == 0, table3_tiny["out"][-3000:]
    src, args = table3_tiny["root"] / "table3_quick", table3_tiny["args"]
    split = args.index("--")
    members = {"vgg/depth/fold=0": False, "vgg_hcc_rwmp/reflectance/fold=0": True}  # with best.ckpt?
    for run, with_ckpt in members.items():  # finished in the uni-modal table's folder
        target = tmp_path / "unimodal_quick" / run
        shutil.copytree(src / run, target,
                        ignore=None if with_ckpt else shutil.ignore_patterns("*.ckpt"))
        model, modality, _ = run.split("/")
        cfg = compose_train(["experiment=quick", "experiment_name=unimodal_quick",
                             f"paths.output_root={tmp_path}", "data=synthetic", f"model={model}",
                             f"data.modality={modality}", "fold=0", *args[split + 1:]])
        metrics = json.loads((target / "metrics.json").read_text())
        (target / "metrics.json").write_text(json.dumps({**metrics, "config_key": config_key(cfg)}))
    common = ["experiment=quick", "experiment_name=table3_quick", f"paths.output_root={tmp_path}",
              "data=synthetic"]
    runs = reproduce.plan("table3", common, [0], args[split + 1:], ("unimodal_quick",))
    by_model = {r["cfg"].model.name: r for r in runs}
    assert by_model["vgg"]["twin"] is None and by_model["vgg"]["no_checkpoint"] == "twin"
    assert by_model["vgg_hcc_rwmp"]["twin"] == tmp_path / "unimodal_quick" / "vgg_hcc_rwmp/reflectance/fold=0"
    assert "no_checkpoint" not in by_model["vgg_hcc_rwmp"]
    monkeypatch.setattr(reproduce, "estimate", untimed)  # the plan, not its timing
    plan_args = [a if not a.startswith("outputs=") else f"outputs={tmp_path}" for a in args[:split]]
    plan_args += ["plan=true", *args[split:]]
    assert reproduce.main(plan_args) == 0
    out = capsys.readouterr().out
    assert "0 already done, 1 finished in another table's folder (reused" in out
    assert ("1 runs finished in another table's folder have no best.ckpt, which this table's "
            f"member fusions load: trained here (first: {tmp_path}/table3_quick/vgg/depth/fold=0)") in out
    # the same member finished in the table's own folder, without its checkpoint
    shutil.copytree(src / "vgg/depth/fold=0", tmp_path / "table3_quick" / "vgg/depth/fold=0",
                    ignore=shutil.ignore_patterns("*.ckpt"))
    runs = reproduce.plan("table3", common, [0], args[split + 1:], ("unimodal_quick",))
    vgg = next(r for r in runs if r["cfg"].model.name == "vgg")
    assert vgg["done"] and vgg["no_checkpoint"] == "done"
    assert reproduce.main(plan_args) == 0
    out = capsys.readouterr().out
    assert "1 finished runs have no best.ckpt, which this table's member fusions load" in out
    # once its fusions are done, a member's checkpoint is needed by none
    for fusion in ("softmax_average", "adaptive_fusion", "paper_gate"):  # the last, a variant's folder
        shutil.copytree(src / fusion, tmp_path / "table3_quick" / fusion)
    runs = reproduce.plan("table3", common, [0], args[split + 1:], ("unimodal_quick",))
    assert not any(r.get("no_checkpoint") for r in runs)


def test_table_title_names_each_models_rate_and_epochs():
    from mpo_lightning.reproduce import _per_model, _precision, _schedule, _validation
    from mpo_lightning.runs.config import compose_train

    def runs(profile, *models):  # as the profile resolves them
        return [{"cfg": compose_train([f"experiment={profile}", f"model={m}"])} for m in models]

    quick = runs("quick", "vgg", "vgg_hcc", "resnet20")
    assert _per_model(quick, lambda c: float(c.optim.lr)) == "0.01 (resnet20 0.05)"
    assert _per_model(quick, lambda c: int(c.trainer.max_epochs)) == "8 (resnet20 16)"
    assert _schedule(quick) == ", cosine"
    assert _validation(quick) == ", trained on every set but the test one (no validation)"
    random = ["experiment=quick", "data.val_split=random", "data.val_fraction=0.2"]
    held_out = [{"cfg": compose_train(random)}]
    assert _validation(held_out) == ", validation a random 20% of the training scans"
    bf16 = [{"cfg": compose_train(["experiment=quick", "trainer.precision=bf16-mixed"])}]
    assert _precision(bf16) == "precision bf16-mixed"
    fusions = runs("quick", "vgg", "early_fusion")  # the fusions take the profile's defaults
    assert _per_model(fusions, lambda c: int(c.trainer.max_epochs)) == "8"
    paper = runs("paper", "vgg", "resnet20")
    assert _per_model(paper, lambda c: float(c.optim.lr)) == f"{float(paper[0]['cfg'].optim.lr):g}"
    assert _schedule(paper) == "" and _validation(paper) == ""


def _unit(step_s=1.0, eval_scan_s=0.0, figures_scan_s=0.0):
    return lambda cfg: {"step_s": step_s, "eval_scan_s": eval_scan_s, "figures_scan_s": figures_scan_s}


def test_estimate_counts_the_scans_the_validation_split_leaves_to_train():
    """The plan's bound steps through the training scans that ``data.val_split`` leaves: all
    nine non-test sets with ``none`` (the quick profile), eight with ``set``."""
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.estimate import estimate

    batches = {}
    for split in ("none", "set", "random"):
        cfg = compose_train(["experiment=quick", "model=vgg", f"data.val_split={split}"])
        assert cfg.data.preset == "quick" and cfg.data.batch_size == 64 and cfg.trainer.max_epochs == 8
        batches[split] = estimate([{"done": False, "cfg": cfg}], timer=_unit())["train"] / 8
    # 20 scans in each of 6 x 10 sets: 1080, 960 and 1080 - 6 * 18 training scans
    assert batches == pytest.approx({"none": 17, "set": 15, "random": 16})
    timed = []  # one timing per shape: depth and reflectance are one channel each, and a
    # member fusion's folds differ only in their members' checkpoints
    runs = [{"done": False, "cfg": compose_train(["experiment=quick", f"model={m}",
                                                  f"data.modality={x}", f"fold={k}"])}
            for m, modalities in (("vgg", ("depth", "reflectance")), ("resnet20", ("depth", "reflectance")),
                                  ("adaptive_fusion", ("both",)), ("softmax_average", ("both",)))
            for x in modalities for k in (0, 1)]
    estimate(runs, timer=lambda cfg: timed.append(cfg) or _unit()(cfg))
    assert sorted(c.model.name for c in timed) == ["adaptive_fusion", "resnet20", "softmax_average", "vgg"]


def test_estimate_counts_validation_every_epoch_and_the_test_with_its_figure_data():
    """Validation costs one evaluation pass a scan every epoch; the test one a test scan plus
    its figure data, and the figure data of Grad-CAM's 24 fixed scans; a model with nothing
    to train (softmax average) costs its test only."""
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.estimate import FIXED_EXAMPLES, estimate

    cfg = compose_train(["experiment=quick", "model=vgg", "data.val_split=set"])  # 960 / 120 / 120
    got = estimate([{"done": False, "cfg": cfg}] * 2, timer=_unit(1, 2, 3))
    train, test = 8 * (15 * 1 + 120 * 2), 120 * (2 + 3) + FIXED_EXAMPLES * 3
    assert got == {"train": 2 * train, "test": 2 * test, "by_model": {"vgg": 2 * (train + test)}}
    bare = compose_train(["experiment=quick", "model=vgg", "~callbacks.gradcam"])
    assert estimate([{"done": False, "cfg": bare}], timer=_unit(1, 2, 3))["test"] == 120 * 5
    mean = compose_train(["experiment=quick", "model=softmax_average"])
    assert estimate([{"done": False, "cfg": mean}], timer=_unit(0.0, 2.0, 3.0))["train"] == 0
    assert estimate([{"done": True, "cfg": cfg}], timer=_unit()) == {"train": 0, "test": 0, "by_model": {}}


def test_estimate_counts_the_gates_member_passes_and_its_cross_fitted_members():
    """The adaptive fusion's gate: its members run once over every view of the gate's scans,
    then the gate steps through those rows; ``oof`` first trains ``gate_folds`` copies of each
    member on (k - 1) / k of the training scans, as many steps as the member, and scores every
    view."""
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.estimate import estimate

    def timer(cfg):
        return {"step_s": 1.0, "eval_scan_s": 2.0, "figures_scan_s": 0.0,
                "member_step_s": {"depth": 3.0, "reflectance": 5.0}}

    def train_s(*overrides):
        cfg = compose_train(["experiment=quick", "model=adaptive_fusion", *overrides])
        return estimate([{"done": False, "cfg": cfg}], timer=timer)["train"]

    # 1080 training scans (val_split=none), batches of 64, 8 epochs; the default's 3 views
    assert train_s("model.gate_data=train") == 3 * 1080 * 2 + 8 * 51
    one = ("model.gate_views=1", "model.gate_corrupt=null")
    assert train_s("model.gate_data=train", *one) == 1080 * 2 + 8 * 17
    assert train_s("model.gate_data=train", "model.gate_views=4") == 4 * 1080 * 2 + 8 * 68
    # two copies a member, each 16 epochs (its member's steps) of ceil(540 / 64) = 9, scoring
    assert train_s("model.gate_data=oof", *one) == 2 * 1080 * 2 + 2 * 9 * 16 * (3 + 5) + 8 * 17
    # val: the 120 scans of set k + 1, and no validation pass (they are the gate's data); with
    # the default's lean, one pass over the 960 training scans too (the typicality's reference)
    val = ("model.gate_data=val", "data.val_split=set", *one)
    assert train_s(*val, "model.gate_typicality=0") == 120 * 2 + 8 * 2
    assert train_s(*val) == 120 * 2 + 960 * 2 + 8 * 2
    assert train_s(*val, "model.gate_typicality=0", "model.gate_input=probs+typicality") == (
        120 * 2 + 960 * 2 + 8 * 2)  # the scores read as input need the same reference


def test_the_timing_measures_what_each_model_does_at_train_and_test():
    """Measured here on untrained weights (a member fusion's members built from their model
    names: their checkpoints need not exist): softmax average trains nothing, the gate does;
    the figure data costs nothing once both callbacks are off."""
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.estimate import time_model

    small = ["experiment=quick", "model_width=0.125", "data.batch_size=8", "trainer.precision=32-true"]
    t = {m: time_model(compose_train([*small, f"model={m}"]))
         for m in ("vgg_hcc_rwmp", "softmax_average", "adaptive_fusion")}
    assert t["softmax_average"]["step_s"] == 0 < t["adaptive_fusion"]["step_s"]
    assert all(v["eval_scan_s"] > 0 and v["figures_scan_s"] > 0 for v in t.values())
    off = time_model(compose_train([*small, "model=vgg", "~callbacks.gradcam", "~callbacks.rotation"]))
    assert off["figures_scan_s"] == 0 and off["step_s"] > 0


def test_the_plan_composes_a_run_once_and_its_folds_are_that_config_with_the_fold_set():
    """``reproduce``'s plan composes each run once and sets ``fold`` in a copy for its other
    folds; that is only right while nothing in the configs reads the fold except through
    ``${fold}``: every config file is walked for a ``fold`` key, and a plain run and a member
    fusion (whose members' checkpoints are per fold), in both profiles, resolve alike."""
    from omegaconf import OmegaConf

    from mpo_lightning.reproduce import fold_composer
    from mpo_lightning.runs.config import CONF, compose_train

    def fold_values(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k == "fold":
                    yield v
                yield from fold_values(v)
        elif isinstance(node, list):
            for v in node:
                yield from fold_values(v)

    found = []
    for path in sorted(CONF.rglob("*.yaml")):
        node = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
        found += [(path.relative_to(CONF).as_posix(), v) for v in fold_values(node)]
    assert ("train.yaml", 0) in found
    assert all(v == "${fold}" for p, v in found if p != "train.yaml"), found

    compose = fold_composer()
    for profile, model in (("quick", "vgg_hcc_rwmp"), ("paper", "adaptive_fusion")):
        run = [f"experiment={profile}", f"model={model}", "experiment_name=t"]
        first = compose([*run, "fold=0"])
        copied = compose([*run, "fold=7"])
        direct = compose_train([*run, "fold=7"])
        assert OmegaConf.to_container(copied, resolve=True) == OmegaConf.to_container(direct, resolve=True)
        assert first.fold == 0 and first.run_dir.endswith("fold=0")  # the first is not changed
    assert "fold=7" in copied.model.members.depth.ckpt


def test_a_plan_on_a_missing_scan_folder_is_one_line_naming_it(tmp_path, capsys):
    """The plan checks the data of every run, done or not, before anything is timed or
    started: a ``--data-root`` that is not there is one line and exit code 2."""
    from mpo_lightning import reproduce
    from mpo_lightning.core.cli import run_tool

    missing = tmp_path / "no-such-mpo"
    with pytest.raises(SystemExit) as exit_:  # as the command line runs it
        run_tool(reproduce.main, ["unimodal", "--quick", "--data", "mpo_sparse", "--data-root",
                                  str(missing), "--folds", "0", "--plan", "--outputs", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert exit_.value.code == 2 and err.count("\n") == 0
    assert str(missing) in err and "no such directory" in err
    assert not (tmp_path / "out").exists()


def test_a_folder_named_for_a_precision_plans_its_runs_in_it(tmp_path, monkeypatch, capsys):
    # trainer.precision follows the machine (bf16 where it is fast): a ledger of fp32 runs,
    # planned in bf16, would count as not done and be trained again into itself
    from mpo_lightning import reproduce
    from mpo_lightning.core.hardware import default_precision

    assert reproduce.folder_precision(Path("results/32-true"), ["a=1"]) == [
        "a=1", "trainer.precision=32-true"]
    assert reproduce.folder_precision(Path("results/32-true"), ["trainer.precision=bf16-mixed"]) == [
        "trainer.precision=bf16-mixed"]  # what the user gives wins
    assert reproduce.folder_precision(Path("results/32-true"), ["++trainer.precision=bf16-mixed"]) == [
        "++trainer.precision=bf16-mixed"]
    assert reproduce.folder_precision(Path("outputs"), []) == []
    other = "bf16-mixed" if default_precision() == "32-true" else "32-true"
    folder = tmp_path / "results" / other
    runs = []
    monkeypatch.setattr(reproduce, "estimate", lambda r: runs.extend(r) or {"train": 0.0, "test": 0.0})
    assert reproduce.main(["unimodal", "--quick", "--folds", "0", "--outputs", str(folder),
                           "--plan"]) == 0
    assert f"precision: {other}, the folder's" in capsys.readouterr().out
    assert len(runs) == 10 and {str(r["cfg"].trainer.precision) for r in runs} == {other}
