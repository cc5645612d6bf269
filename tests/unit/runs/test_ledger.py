"""The results ledger (``results/``): what it keeps and refuses, and that every run it holds
agrees with itself, so a hand-edited or half-copied figure in the README's tables shows."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.core.errors import ConfigError
from mpo_lightning.runs.ledger import keep
from tests.helpers import REPO

LEDGER = REPO / "results"


def _run(root: Path, model: str, fold: int, precision: str | None = "32-true") -> Path:
    run = root / "unimodal_quick" / model / "depth" / f"fold={fold}"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "best.ckpt").write_bytes(b"\0" * 64)
    (run / "train.log").write_text("log\n")
    metrics = {"model": model, "modality": "depth", "fold": fold, "total": 50.0}
    if precision:
        metrics["precision"] = precision
    (run / "metrics.json").write_text(json.dumps(metrics))
    return run


def test_keep_copies_metrics_and_tables_only_in_the_same_layout(tmp_path):
    out, ledger = tmp_path / "out", tmp_path / "results" / "32-true"
    _run(out, "vgg", 0)
    _run(out, "gist_svm", 0, precision=None)  # the SVM baselines have no precision
    (out / "unimodal_quick" / "unimodal.md").write_text("| table |\n")
    (out / "unimodal_quick" / "vgg" / "depth" / "fold=0" / "gradcam.json").write_text("{}\n")
    assert keep(out, ledger) == {"new": 4, "updated": 0, "unchanged": 0, "rekeyed": 0}
    kept = sorted(str(p.relative_to(ledger)) for p in ledger.rglob("*") if p.is_file())
    assert kept == ["unimodal_quick/gist_svm/depth/fold=0/metrics.json", "unimodal_quick/unimodal.md",
                    "unimodal_quick/vgg/depth/fold=0/gradcam.json",  # the Grad-CAM figures' data
                    "unimodal_quick/vgg/depth/fold=0/metrics.json"]
    assert keep(out, ledger) == {"new": 0, "updated": 0, "unchanged": 4, "rekeyed": 0}
    testing = _run(out, "vgg", 1)  # a run still at its test: figure data, no metrics.json yet
    (testing / "metrics.json").unlink()
    (testing / "gradcam.json").write_text("{}\n")
    assert keep(out, ledger)["new"] == 0 and not (ledger / testing.relative_to(out)).exists()
    (out / "unimodal_quick" / "unimodal.md").write_text("| table, re-made |\n")
    assert keep(out, ledger)["updated"] == 1
    assert (ledger / "unimodal_quick" / "unimodal.md").read_text() == "| table, re-made |\n"


def test_a_kept_run_names_no_folder_of_the_machine_it_ran_on(tmp_path):
    out, ledger = tmp_path / "out", tmp_path / "results" / "32-true"
    run = _run(out, "adaptive_fusion", 0)
    root, twin = str(out), "/elsewhere/runs9/unimodal_quick/vgg/depth/fold=0"
    metrics = {"model": "adaptive_fusion", "fold": 0, "total": 50.0, "precision": "32-true",
               "best_checkpoint": f"{run}/checkpoints/best.ckpt", "reused_from": twin,
               "config": {"paths": {"output_root": root, "cache_dir": "data/cache"}, "run_dir": str(run),
                          "members": {"depth": {"ckpt": f"{root}/unimodal_quick/vgg/depth/fold=0/b.ckpt",
                                                "make": f"python -m x paths.output_root={root} fold=0"}}}}
    (run / "metrics.json").write_text(json.dumps(metrics))
    keep(out, ledger)
    text = (ledger / "unimodal_quick" / "adaptive_fusion" / "depth" / "fold=0" / "metrics.json").read_text()
    assert str(tmp_path) not in text and "/elsewhere" not in text
    kept = json.loads(text)
    assert kept["best_checkpoint"] == "checkpoints/best.ckpt"  # relative to the run, as train writes it
    assert kept["reused_from"] == "OUTPUTS/unimodal_quick/vgg/depth/fold=0"
    assert kept["config"]["run_dir"] == "OUTPUTS/unimodal_quick/adaptive_fusion/depth/fold=0"
    assert kept["config"]["members"]["depth"]["make"] == "python -m x paths.output_root=OUTPUTS fold=0"
    assert kept["config"]["paths"]["cache_dir"] == "data/cache" and kept["total"] == 50.0


def test_keep_refuses_another_precision_and_a_damaged_file_writing_nothing(tmp_path):
    ledger = tmp_path / "results" / "32-true"
    _run(tmp_path / "a", "vgg", 0)
    keep(tmp_path / "a", ledger)
    _run(tmp_path / "b", "vgg", 1, precision="bf16-mixed")
    with pytest.raises(ConfigError, match=r"fold=1/metrics.json: trained in bf16-mixed.*one ledger"):
        keep(tmp_path / "b", ledger)
    bad = _run(tmp_path / "c", "vgg", 2) / "metrics.json"
    bad.write_text('{"model": "vgg", "tot')  # cut off mid-write
    with pytest.raises(ConfigError, match=r"fold=2/metrics.json: not a readable"):
        keep(tmp_path / "c", ledger)
    assert sorted(p.parent.name for p in ledger.rglob("metrics.json")) == ["fold=0"]


def test_a_kept_run_counts_as_done_in_the_ledger_also_with_a_legacy_key(tmp_path):
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.resume import config_key, config_keys, finished_metrics

    out, ledger = tmp_path / "out", tmp_path / "results" / "32-true"
    run = ["experiment=quick", "experiment_name=unimodal_quick", "model=vgg", "fold=3"]
    where = {root: compose_train([*run, f"paths.output_root={root}"]) for root in (out, ledger)}
    for fold_dir, legacy in ((out / "legacy", True), (out / "now", False)):
        (fold_dir / "metrics.json").parent.mkdir(parents=True)
        overrides = [*run, f"paths.output_root={out}"]
        (fold_dir / "status.json").write_text(json.dumps({"overrides": overrides}))
        (fold_dir / "metrics.json").write_text(json.dumps({
            "model": "vgg", "config_key": config_key(where[out], legacy=legacy)}))
    assert config_key(where[out], legacy=True) != config_key(where[ledger], legacy=True)
    assert keep(out, ledger)["rekeyed"] == 1  # the legacy one; the other is placeless already
    for name in ("legacy", "now"):
        assert finished_metrics(ledger / name, config_keys(where[ledger])) is not None, name
        assert finished_metrics(out / name, config_keys(where[out])) is not None, name


def test_rekey_in_place_makes_a_moved_folders_finished_runs_count_as_done(tmp_path, capsys):
    import shutil

    from mpo_lightning.ledger import main
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.resume import config_key, config_keys, finished_metrics

    old, moved = tmp_path / "old", tmp_path / "moved"
    run = ["experiment=quick", "experiment_name=unimodal_quick", "model=vgg", "fold=3"]
    fold_dir = old / "unimodal_quick" / "vgg" / "depth" / "fold=3"
    fold_dir.mkdir(parents=True)
    (fold_dir / "status.json").write_text(json.dumps({"overrides": [*run, f"paths.output_root={old}"]}))
    (fold_dir / "metrics.json").write_text(json.dumps({
        "model": "vgg", "total": 91.5, "config_key": config_key(
            compose_train([*run, f"paths.output_root={old}"]), legacy=True)}))
    shutil.move(old, moved)
    here = config_keys(compose_train([*run, f"paths.output_root={moved}"]))
    run_dir = moved / "unimodal_quick" / "vgg" / "depth" / "fold=3"
    assert finished_metrics(run_dir, here) is None  # the old folder's path is in its key
    # a damaged metrics.json beside it: one error naming that file, and no file rewritten
    damaged = _run(moved, "vgg_hcc", 1) / "metrics.json"
    damaged.write_text('{"model": "vgg_hcc", "to')
    before = (run_dir / "metrics.json").read_text()
    with pytest.raises(ConfigError, match=r"vgg_hcc/depth/fold=1/metrics.json: not a readable"):
        main(["--rekey", str(moved)])
    assert (run_dir / "metrics.json").read_text() == before
    damaged.unlink()
    assert main(["--rekey", str(moved)]) == 0
    assert "1 runs' legacy config keys made placeless (in place)" in capsys.readouterr().out
    assert finished_metrics(run_dir, here)["total"] == 91.5  # done again, nothing else changed
    assert main(["--rekey", str(moved)]) == 0 and "0 runs'" in capsys.readouterr().out
    with pytest.raises(ConfigError, match="OUTPUTS rekey=true alone"):  # a ledger, or rekey alone
        main([str(moved)])


def _ledger_runs() -> list[Path]:
    return sorted(LEDGER.rglob("metrics.json"))


def test_the_ledger_holds_runs():
    assert _ledger_runs(), f"{LEDGER} holds no metrics.json: the README's tables rest on it"


def _ledger_tables() -> list[Path]:
    from mpo_lightning.paper.tables import table_names

    # by name: a figures/README.md drawn from the ledger (left out of git) is no table
    return sorted(p for p in LEDGER.glob("*/*/*.md") if p.stem in table_names())


@pytest.mark.parametrize("md", _ledger_tables(), ids=lambda p: str(p.relative_to(LEDGER)))
def test_a_ledger_table_is_what_its_runs_give(md, tmp_path):
    """The kept table, all three files, is what ``reproduce`` writes from the runs beside it:
    a hand-edited cell or a run changed after the table was made shows here."""
    from mpo_lightning.paper.tables import write_tables

    title = md.read_text().splitlines()[0].removeprefix("### ")
    write_tables(md.parent, md.stem, tmp_path, title, n_folds=10)
    for suffix in (".md", ".csv", ".tex"):
        kept = md.with_suffix(suffix)
        assert (tmp_path / kept.name).read_bytes() == kept.read_bytes(), kept.name


@pytest.mark.parametrize("path", _ledger_runs(), ids=lambda p: str(p.relative_to(LEDGER)))
def test_every_ledger_run_agrees_with_itself(path):
    m = json.loads(path.read_text())
    # results/<precision>/..., a ledger in the making (results/next/<precision>/...) or the
    # sim2real runs (results/sim2real/<precision>/seed=<n>/...)
    where = path.relative_to(LEDGER).parts
    precision_dir = where[1] if where[0] in ("next", "sim2real") else where[0]
    _experiment, model, modality, fold_dir = path.parts[-5:-1]
    if where[0] == "sim2real":
        assert where[2] == f"seed={m['config']['seed']}"
    assert (m["model"], m["modality"], f"fold={m['fold']}") == (model, modality, fold_dir)
    if "precision" in m:  # a CNN run: one ledger, one precision
        assert m["precision"] == precision_dir
    assert 0 <= m["total"] <= 100 and set(m["per_category"]) == set(CATEGORIES)
    if "confusion" in m:  # rows: true category, columns: predicted
        c = np.asarray(m["confusion"])
        assert c.sum() == m["n_test"]
        assert m["total"] == pytest.approx(100 * np.trace(c) / c.sum(), abs=1e-3)
        per_row = 100 * np.diag(c) / np.maximum(c.sum(1), 1)
        assert [m["per_category"][k] for k in CATEGORIES] == pytest.approx(per_row.tolist(), abs=1e-3)


def test_keep_takes_sim2real_s_scores_and_grad_cam_data_not_its_model_or_pictures(tmp_path):
    out, ledger = tmp_path / "out", tmp_path / "results" / "sim2real" / "32-true" / "seed=0"
    run = out / "sim2real" / "vgg" / "depth" / "fold=0"
    (run / "checkpoints").mkdir(parents=True)
    (run / "metrics.json").write_text(json.dumps({"model": "vgg", "total": 96.1, "precision": "32-true"}))
    folder = out / "sim2real"
    for name in ("eval.csv", "table.md", "model.ckpt", "explain/a.pcd.json", "explain/a.pcd.png",
                 "other/b.json"):
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("x\n")
    (out / "eval.csv").write_text("not sim2real's\n")
    keep(out, ledger)
    kept = sorted(str(p.relative_to(ledger)) for p in ledger.rglob("*") if p.is_file())
    assert kept == ["sim2real/eval.csv", "sim2real/explain/a.pcd.json", "sim2real/table.md",
                    "sim2real/vgg/depth/fold=0/metrics.json"]


SIM2REAL = sorted((LEDGER / "sim2real" / "32-true").glob("seed=*"))


def _sim2real_rows(seed_dir: Path) -> list[dict]:
    import csv

    return list(csv.DictReader((seed_dir / "sim2real" / "eval.csv").open()))


def test_the_readme_s_sim_to_real_table_and_figure_are_the_ledger_s(tmp_path):
    """The README's sim-to-real table (a cell per scan and seed), its summary and the caption of
    its Grad-CAM figure are what results/sim2real holds; the figure is drawn from the ledger's
    data with no checkpoint."""

    from mpo_lightning.explain import explain
    from tests.conftest import SHARED

    assert [p.name for p in SIM2REAL] == ["seed=0", "seed=1", "seed=2"]
    readme = (LEDGER.parent / "README.md").read_text()
    lines = [line for line in readme.splitlines() if line.startswith("| ")]
    head = next(i for i, line in enumerate(lines) if line.startswith("| scan (sensor) | true |"))
    assert lines[head].split("|")[3:6] == [" seed 0 ", " seed 1 ", " seed 2 "]
    runs = [_sim2real_rows(p) for p in SIM2REAL]
    cells = [[c.strip() for c in line.split("|")[2:-1]] for line in lines[head + 2: head + 2 + len(runs[0])]]
    for i, row in enumerate(cells):
        true = runs[0][i]["label"]
        assert row[0] == true
        assert row[1:] == [f"{r[i]['category']} {float(r[i]['p_' + true]):.2f}" for r in runs], row
    means = [np.mean([float(r["p_" + r["label"]]) for r in rows]) for rows in runs]
    right = [str(sum(int(r["correct"]) for r in rows)) for rows in runs]
    summary = f"{', '.join(right[:-1])} and {right[-1]} of {len(runs[0])} right (seeds 0, 1, 2)"
    assert summary in readme.replace("\n", " "), summary
    assert f"mean p(true) {min(means):.2f}–{max(means):.2f}" in readme
    # the figure: seed 0 on the Singapore street, and its caption's two top probabilities
    data_path = SIM2REAL[0] / "sim2real" / "explain" / "nuscenes_n015_lidar_top.pcd.bin.json"
    data = json.loads(data_path.read_text())
    top = sorted(zip(data["probabilities"], data["classes"]), reverse=True)[:2]
    caption = f"{top[0][1]} at {100 * top[0][0]:.1f} %, {top[1][1]} {100 * top[1][0]:.1f} %"
    assert "docs/figures/real_gradcam.png" in readme and caption in readme, caption
    if not (SHARED / "real" / "nuscenes_n015_lidar_top.pcd.bin").is_file():
        pytest.skip("the scan the figure shows is not beside this checkout")
    data["input"] = str(SHARED / "real" / Path(data["input"]).name)  # the data names it from the repo root
    (tmp_path / "d.json").write_text(json.dumps(data))
    assert not (data_path.parent / data["ckpt"]).exists()  # the ledger keeps no model
    explain([f"data={tmp_path / 'd.json'}", f"out={tmp_path / 'f.png'}"])
    assert (tmp_path / "f.png").stat().st_size > 10_000


DOCS_FIGURES = LEDGER.parent / "docs" / "figures" / "quick"  # the README's and docs' figures
FIGURES_LEDGER = LEDGER / "32-true" / "unimodal_quick"  # what `make readme-figures` draws them from


def _same(kept, made, where: str = "") -> None:
    """Nested JSON equal, numbers to 1e-6."""
    if isinstance(kept, dict):
        assert isinstance(made, dict) and sorted(kept) == sorted(made), where
        for k in kept:
            _same(kept[k], made[k], f"{where}/{k}")
    elif isinstance(kept, list):
        assert isinstance(made, list) and len(kept) == len(made), where
        for i, (a, b) in enumerate(zip(kept, made)):
            _same(a, b, f"{where}[{i}]")
    elif isinstance(kept, (int, float)) and not isinstance(kept, bool):
        assert made == pytest.approx(kept, abs=1e-6), where
    else:
        assert kept == made, where


def test_the_docs_figures_are_what_the_ledger_gives(tmp_path):
    """Every figure in docs/figures/quick keeps its numbers beside it, and they are what the
    ledger's files give now: a figure of runs the ledger does not hold (an older simulator, a
    re-run not drawn again) shows here."""
    from mpo_lightning.paper import figures as F

    pictures = sorted(p.stem for p in DOCS_FIGURES.glob("*.png"))
    assert pictures == ["confusion", "examples", "gradcam_average_depth",
                        "gradcam_average_reflectance", "gradcam_rotation", "rotation"]
    kept = {name: json.loads((DOCS_FIGURES / f"{name}.json").read_text()) for name in pictures}
    # drawn again from the ledger's files, the numbers come out the same
    runs = F.Runs(FIGURES_LEDGER)
    F.confusion_figure(FIGURES_LEDGER, tmp_path)
    F.rotation_figure(runs, tmp_path)
    F.gradcam_average_figure(runs, tmp_path)
    assert not runs.lacking, runs.lacking  # every run of the ledger has its figure data
    for name in ("confusion", "rotation", "gradcam_average_depth", "gradcam_average_reflectance"):
        _same(kept[name], json.loads((tmp_path / f"{name}.json").read_text()), name)
    # and read straight from the runs' files: the confusion counts, the rotation means per angle
    for key, entry in kept["confusion"].items():
        model, modality = key.split("/")
        mats = [json.loads((r / "metrics.json").read_text())["confusion"]
                for r in F.fold_runs(FIGURES_LEDGER, model, modality).values()]
        assert entry["folds"] == len(mats) == 10 and entry["counts"] == np.sum(mats, 0).tolist()
    assert len(kept["rotation"]) == 10  # five models, two modalities
    for key, curve in kept["rotation"].items():
        model, modality = key.split("/")
        acc = [json.loads((r / "metrics.json").read_text())["rotation"]["accuracy"]
               for r in F.fold_runs(FIGURES_LEDGER, model, modality).values()]
        assert curve["folds"] == 10 and len(curve["angle"]) == F.ANGLES + 1
        assert curve["mean"] == pytest.approx(np.mean(acc, 0).tolist(), abs=1e-9), key
    for modality in F.MODALITIES:  # every category's average has its extent, or says why not
        for key, entry in kept[f"gradcam_average_{modality}"].items():
            assert entry["correct"] > 0, key
            assert entry["relu_max"][""] > 1e-3 or entry["signed_positive_share"][""] == 0, key
    # the figures of scans: which scans is the ledger's (the fixed examples of fold 0)
    for key, entry in kept["gradcam_rotation"].items():
        model, modality, category = key.split("/")
        g = json.loads((FIGURES_LEDGER / model / modality / "fold=0" / "gradcam.json").read_text())
        ex = next(e for e in g["examples"] if e["class"] == CATEGORIES.index(category))
        assert (entry["index"], entry["pred"]) == (ex["index"], ex["pred"]), key
    assert len(kept["gradcam_rotation"]) == 8  # coast and residential, two modalities, the pair
    assert kept["examples"]["folds"] == F.example_folds(FIGURES_LEDGER) == [0, 5]
    assert sorted(kept["examples"]["scans"]) == sorted(CATEGORIES)


def test_the_readme_s_headline_table_is_the_ledger_s_table3():
    """Each row of the README's headline table is its row of the kept table3 (the total and the
    paper's number), in the same order: a README left behind by a re-run shows here."""
    from itertools import takewhile

    readme = (LEDGER.parent / "README.md").read_text().splitlines()
    head = readme.index("| Input | Approach | Total (ours) | Paper |")
    ours = [[c.strip().strip("*") for c in line.split("|")[1:-1]]  # the table's rows, to its end
            for line in takewhile(lambda line: line.startswith("| "), readme[head + 2:])]
    kept = (LEDGER / "32-true" / "table3_quick" / "table3.md").read_text().splitlines()
    rows = [[c.strip() for c in line.split("|")[1:-1]] for line in kept
            if line.startswith(("| depth", "| reflectance"))]
    want = [[r[0], r[1], r[-1].split(" (")[0], r[-1].split(" (")[1].split(",")[0]] for r in rows]
    assert ours == want and len(want) == 7


def test_the_heldout_world_s_tables_are_the_ledger_s():
    """docs/sim-to-real.md's and the README's held-out world figures, from
    results/heldout/sim2real-32-true-epyc: each seed's accuracy, per category and confident
    wrong answers, and the OOD scores' AUROCs and the abstain table."""
    import re

    folder = REPO / "results" / "heldout" / "sim2real-32-true-epyc"
    seeds = [json.loads((folder / f"seed={s}.json").read_text()) for s in range(3)]
    study = json.loads((folder / "ood_study.json").read_text())
    doc = (REPO / "docs" / "sim-to-real.md").read_text().split("## On the held-out world", 1)[1]
    for s, scores in enumerate(seeds):
        row = re.search(rf"^\| `sim2real`, seed {s} \| (.*)$", doc, re.M)[1].split(" | ")
        per = [float(v) for v in row[1:7]]
        assert row[0] == f"**{scores['accuracy']:.2f} %**" and per == list(scores["per_category"].values())
        wrong = scores["n"] - sum(scores["confusion"][i][i] for i in range(6))
        assert row[8].startswith(f"{scores['wrong_confident']} of {wrong}")
        assert study[s]["accuracy"] == scores["accuracy"]
    aurocs = {k: " / ".join(f"{r['auroc_wrong'][k]:.3f}" for r in study) for k in study[0]["auroc_wrong"]}
    assert f"AUROC of {aurocs['normalised_entropy']}" in doc.replace("\n", " ")
    assert f"{aurocs['1-max_p']} for 1 − max p" in doc.replace("\n", " ")
    assert f"{aurocs['energy']} for the energy" in doc.replace("\n", " ")
    for t in ("0.5", "0.3", "0.2", "0.1"):
        row = re.search(rf"^\| {t} \| (.*) \|$", doc, re.M)[1].split(" | ")
        figures = [[r["abstain"][t][k] for r in study] for k in
                   ("right_kept", "wrong_abstained", "answered_accuracy", "wrong_answered_above_0.8")]
        assert row[0] == " / ".join(f"{100 * v:.1f}" for v in figures[0]) + " %"
        assert row[1] == " / ".join(f"{100 * v:.0f}" for v in figures[1]) + " %"
        assert row[2] == " / ".join(f"{v:.1f}" for v in figures[2]) + " %"
        assert row[3] == " / ".join(str(v) for v in figures[3])
    for name, files in (("`sim2real` before scene scale (open streets, share 0.5)", "seed={}.json"),
                        ("− open streets", "no_open_streets_seed={}.json"),
                        ("+ scene scale (`data.augment.depth_scale=[0.8,1.25]`): "
                         "the profile until 2026-12-25",
                         "depth_scale_seed={}.json"),
                        ("+ scene scale − open streets", "depth_scale_no_open_streets_seed={}.json"),
                        ("+ scene scale − open streets + variety (`data.randomize.variety=0.5`)",
                         "depth_scale_no_open_streets_variety_seed={}.json"),
                        ("+ scene scale − sensor randomisation (`data.randomize.sensors=null`)",
                         "no_sensors_seed={}.json"),
                        ("+ scene scale − mount height randomisation (`data.randomize.mount_height=null`)",
                         "no_mount_height_seed={}.json"),
                        ("+ scene scale − hidden rings randomisation (`data.randomize.roof_rings=null`)",
                         "no_roof_rings_seed={}.json"),
                        ("+ scene scale + sector mix (`data.augment.sector_mix=0.5`)",
                         "sector_mix_seed={}.json"),
                        ("+ scene scale + sector mix at a quarter (`data.augment.sector_mix=0.25`)",
                         "sector_mix_0.25_seed={}.json"),
                        ("+ scene scale + three areas a set (`data.randomize.areas_per_set=3`)",
                         "areas_per_set_3_seed={}.json"),
                        ("+ scene scale + three areas a set + sector mix "
                         "(`data.augment.sector_mix=0.5`)", "areas_per_set_3_sector_mix_seed={}.json"),
                        ("+ scene scale + six areas a set (`data.randomize.areas_per_set=6`)",
                         "areas_per_set_6_seed={}.json"),
                        ("+ scene scale + ray drop (`data.augment.ray_drop=0.15`)", "ray_drop_seed={}.json"),
                        ("+ scene scale + six areas a set + ray drop (`data.augment.ray_drop=0.15`): "
                         "**the profile now**",
                         "areas_per_set_6_ray_drop_seed={}.json"),
                        ("+ scene scale + six areas a set + ray drop, 16 epochs (`trainer.max_epochs=16`)",
                         "areas_per_set_6_ray_drop_16_epochs_seed={}.json"),
                        ("+ scene scale + eight areas a set + ray drop (`data.randomize.areas_per_set=8`)",
                         "areas_per_set_8_ray_drop_seed={}.json")):
        runs = [json.loads((folder / files.format(s)).read_text()) for s in range(3)]
        row = re.search(rf"^\| {re.escape(name)} \| (.*) \|$", doc, re.M)[1].split(" | ")
        assert row[0] == " / ".join(f"{r['accuracy']:.2f}" for r in runs) + " %"
        for cell, category in zip(row[1:4], ("urban", "forest", "coast")):
            assert cell == " / ".join(f"{r['per_category'][category]:.1f}" for r in runs)
        if "shared_scans" in runs[0]:  # kept with the runs since the scene-scale ablation
            assert row[4] == ", ".join(f"{r['shared_scans']['right']}/{r['shared_scans']['n']}" for r in runs)
            assert row[5] == " / ".join(f"{r['synthetic_fold0']:.2f}" for r in runs) + " %"
    sensed = doc.split("**The held-out world seen by other sensors.**", 1)[1]
    for name, files in (("`sim2real` before scene scale", "seed={}.json"),
                        ("the scene-scale profile", "depth_scale_seed={}.json"),
                        ("+ scene scale − open streets", "depth_scale_no_open_streets_seed={}.json"),
                        ("+ scene scale − open streets + variety",
                         "depth_scale_no_open_streets_variety_seed={}.json"),
                        ("the scene-scale profile − sensor randomisation", "no_sensors_seed={}.json"),
                        ("the scene-scale profile − mount height randomisation",
                         "no_mount_height_seed={}.json"),
                        ("the scene-scale profile − hidden rings randomisation",
                         "no_roof_rings_seed={}.json"),
                        ("the scene-scale profile + sector mix", "sector_mix_seed={}.json"),
                        ("the scene-scale profile + sector mix at a quarter", "sector_mix_0.25_seed={}.json"),
                        ("the scene-scale profile + three areas a set", "areas_per_set_3_seed={}.json"),
                        ("the scene-scale profile + three areas a set + sector mix",
                         "areas_per_set_3_sector_mix_seed={}.json"),
                        ("the scene-scale profile + six areas a set", "areas_per_set_6_seed={}.json"),
                        ("the scene-scale profile + ray drop", "ray_drop_seed={}.json"),
                        ("the scene-scale profile + six areas a set + ray drop: **the profile now**",
                         "areas_per_set_6_ray_drop_seed={}.json"),
                        ("the scene-scale profile + six areas a set + ray drop, 16 epochs",
                         "areas_per_set_6_ray_drop_16_epochs_seed={}.json"),
                        ("the scene-scale profile + eight areas a set + ray drop",
                         "areas_per_set_8_ray_drop_seed={}.json")):
        level = [json.loads((folder / files.format(s)).read_text())["accuracy"] for s in range(3)]
        other = [json.loads((folder / "sensed" / files.format(s)).read_text()) for s in range(3)]
        assert all(o["randomize"]["sensors"] == ["hdl32e", "hdl64e", "vlp16", "os1-32", "os1-128"]
                   for o in other)
        row = re.search(rf"^\| {re.escape(name)} \| (.*) \|$", sensed, re.M)[1].split(" | ")
        assert row == [" / ".join(f"{v:.2f}" for v in level) + " %",
                       " / ".join(f"{o['accuracy']:.2f}" for o in other) + " %",
                       f"{np.mean([o['accuracy'] for o in other]):.1f} %"], row
    # the hidden rings on a fourth seed: each accuracy and both four-seed means
    rings = doc.split("**Hidden rings alone.**", 1)[1].split("\n\n", 1)[0].replace("\n", " ")
    means = []
    for files in ("depth_scale_seed={}.json", "no_roof_rings_seed={}.json"):
        runs = [json.loads((folder / files.format(s)).read_text()) for s in range(4)]
        assert f"{runs[3]['accuracy']:.2f} %" in rings and runs[3]["shared_scans"]["right"] == 4
        means.append(np.mean([r["accuracy"] for r in runs]))
    assert f"{means[0]:.2f} against {means[1]:.2f} %, {means[1] - means[0]:+.1f} points" in rings
    def paragraph(head):  # the paragraph that starts with head, on one line
        return doc.split(head, 1)[1].split("\n\n", 1)[0].replace("\n", " ")

    def runs_of(files):
        return [json.loads((folder / files.format(s)).read_text()) for s in range(3)]

    def holds(text, runs, bold_ece=False, bold_wrong=False):
        """The paragraph gives the seeds' calibration error, confident wrong answers and shared
        scans' mean p(true); their mean accuracy back."""
        ece = " / ".join(f"{r['ece']:.3f}" for r in runs)
        wrong = " / ".join(str(r["wrong_confident"]) for r in runs)
        assert (f"**{ece}**" if bold_ece else ece) in text, ece
        assert (f"**{wrong}**" if bold_wrong else wrong) in text, wrong
        assert " / ".join(f"{r['shared_scans']['mean_p_true']:.2f}" for r in runs) in text
        return np.mean([r["accuracy"] for r in runs])

    # sector mix against the profile: calibration, confident wrong answers, shared scans
    mix = paragraph("**Sector mix:")
    for files, bold in (("sector_mix_seed={}.json", True), ("depth_scale_seed={}.json", False),
                        ("sector_mix_0.25_seed={}.json", False)):
        holds(mix, runs_of(files), bold_ece=bold)
    # three areas a set against the profile: the means, calibration, confident wrong answers
    areas = paragraph("**More areas a set:")
    means = [holds(areas, runs_of(files))
             for files in ("areas_per_set_3_seed={}.json", "depth_scale_seed={}.json")]
    gain = means[0] - means[1]
    assert f"a mean of {means[0]:.2f} against the profile's {means[1]:.2f} ({gain:+.1f} points" in areas
    six = paragraph("**Six areas a set, the dose.**")
    six_mean = holds(six, runs_of("areas_per_set_6_seed={}.json"))
    assert (f"a mean of {six_mean:.2f} ({six_mean - means[1]:+.1f} over the profile, "
            f"{six_mean - means[0]:+.1f} over three areas") in six
    together = paragraph("**Three areas a set with sector mix.**")
    mean = holds(together, runs_of("areas_per_set_3_sector_mix_seed={}.json"), bold_wrong=True)
    assert f"a mean of {mean:.2f}: {mean - means[1]:+.1f} over the profile" in together
    assert f"{means[0] - mean:.1f} below three areas alone" in together
    # ray drop alone and with six areas: the means against the profile's and six areas', calibration,
    # confident wrong answers, the shared scans' mean p(true), the sensed means
    drop = paragraph("**Ray drop.**")
    for files, against in (("ray_drop_seed={}.json", means[1]),
                           ("areas_per_set_6_ray_drop_seed={}.json", six_mean)):
        mean = holds(drop, runs_of(files))
        other = [json.loads((folder / "sensed" / files.format(s)).read_text())["accuracy"] for s in range(3)]
        assert f"a mean of {mean:.2f} ({mean - against:+.1f} against" in drop, mean
        assert f"{np.mean(other):.1f} % sensed" in drop
    for head, files in (("**Sixteen epochs.**", "areas_per_set_6_ray_drop_16_epochs_seed={}.json"),
                        ("**Eight areas a set, the dose's end.**", "areas_per_set_8_ray_drop_seed={}.json")):
        text = paragraph(head)
        assert f"a mean of {holds(text, runs_of(files)):.2f}" in text
    # the ensemble of the profile's seeds and its test-time views
    ensemble = paragraph("**Ensembles and test-time views")
    study = json.loads((folder / "ensemble_study.json").read_text())
    members = [m["plain"]["accuracy"] for m in study["members"]]
    assert f"gets {study['ensemble']['plain']['accuracy']:.2f} %" in ensemble
    assert f"members' {' / '.join(f'{a:.2f}' for a in members)} (mean {np.mean(members):.2f})" in ensemble
    plain = study["ensemble"]["plain"]
    assert f"{plain['ece']:.3f} and {plain['wrong_confident']}" in ensemble
    assert f"the ensemble {study['ensemble']['views']['accuracy']:.2f} %" in ensemble
    assert [m["ckpt"].split(", ")[-2] for m in study["members"]] == [f"seed={s}" for s in range(4)]
    readme = (REPO / "README.md").read_text().replace("\n", " ")

    def accuracies(runs):
        return ", ".join(f"{r['accuracy']:.1f}" for r in runs[:-1]) + f" and {runs[-1]['accuracy']:.1f}"

    profile = [json.loads((p / "sim2real" / "heldout.json").read_text()) for p in SIM2REAL]
    assert f"**{accuracies(profile)} %**" in readme  # the ledger's profile
    assert f"{accuracies(seeds)} % (the profile before it)" in readme  # before scene scale
    scale = [json.loads((folder / f"depth_scale_seed={s}.json").read_text()) for s in range(3)]
    assert f"six areas and ray drop got {accuracies(scale)} %" in readme
    longest = [json.loads((folder / f"areas_per_set_6_ray_drop_16_epochs_seed={s}.json").read_text())
               for s in range(3)]
    sensed = [json.loads((folder / "sensed" / f"areas_per_set_6_ray_drop_16_epochs_seed={s}.json")
                         .read_text()) for s in range(3)]
    assert (f"{np.mean([r['accuracy'] for r in longest]):.1f} % on average ({accuracies(longest)}) and "
            f"{np.mean([r['accuracy'] for r in sensed]):.1f} % sensed") in readme


def test_the_second_machine_s_invariance_table_is_the_ledger_s():
    """docs/sim-to-real.md's table of the AVX-512 EPYC's rows (bf16-mixed, each beside the profile
    re-run there), from results/heldout/sim2real-bf16-mixed-epyc-avx512: every cell of every row,
    and the choice's figures."""
    import re

    folder = REPO / "results" / "heldout" / "sim2real-bf16-mixed-epyc-avx512"
    doc = (REPO / "docs" / "sim-to-real.md").read_text().split("**The network's invariances", 1)[1]
    means = {}
    for name, stem in (("the profile before six areas (re-run here)", "profile"),
                       ("+ six areas a set + ray drop (the ledger's row, re-run here)",
                        "areas_per_set_6_ray_drop"),
                       ("+ HCC + RWMP (`model=vgg_hcc_rwmp`)", "hcc_rwmp"),
                       ("+ six areas a set + ray drop + HCC + RWMP", "areas_per_set_6_ray_drop_hcc_rwmp"),
                       ("+ six areas a set + ray drop + HCC + RWMP over each row's maximum and mean "
                        "(`model.row_pool=max+mean`)", "areas_per_set_6_ray_drop_hcc_rwmp_max_mean"),
                       ("+ six areas a set + ray drop + HCC (`model=vgg_hcc`)",
                        "areas_per_set_6_ray_drop_hcc")):
        runs = [json.loads((folder / f"{stem}_seed={s}.json").read_text()) for s in range(3)]
        sensed = [json.loads((folder / "sensed" / f"{stem}_seed={s}.json").read_text())
                  for s in range(3)]
        assert all("bf16-mixed" in r["machine"] and r["seed"] == s for s, r in enumerate(runs))
        row = re.search(rf"^\| {re.escape(name)} \| (.*) \|$", doc, re.M)[1].split(" | ")
        means[stem] = np.mean([r["accuracy"] for r in runs])
        want = [" / ".join(f"{r['accuracy']:.2f}" for r in runs) + " %", f"{means[stem]:.2f}"]
        want += [" / ".join(f"{r['per_category'][c]:.1f}" for r in runs)
                 for c in ("urban", "forest", "coast", "parking_in")]
        want += [", ".join(f"{r['shared_scans']['right']}/4" for r in runs),
                 " / ".join(f"{r['shared_scans']['mean_p_true']:.2f}" for r in runs),
                 " / ".join(f"{r['synthetic_fold0']:.2f}" for r in runs) + " %",
                 f"{np.mean([o['accuracy'] for o in sensed]):.1f} %"]
        assert row == want, name
    gain = means["areas_per_set_6_ray_drop"] - means["profile"]
    assert f"(mean {means['areas_per_set_6_ray_drop']:.2f}: +{gain:.1f}" in doc.replace("\n", " ")
    # the profile now is that row's recipe
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.sim2real import train_overrides

    cfg = compose_train(train_overrides(REPO / "outputs", []))
    assert cfg.data.randomize.areas_per_set == 6 and cfg.data.augment.ray_drop == 0.15


REMEDIES = {"label_smoothing": "+ label smoothing (`optim.label_smoothing=0.1`)",
            "weight_average": "+ weight averaging (`optim.average_from=0.5`)",
            "more_scans": "+ twice the scans at the same steps (`data.preset=medium trainer.max_epochs=6`)",
            "more_areas": "+ twice the layouts at the same steps (`data.preset=medium "
                          "data.randomize.areas_per_set=12 trainer.max_epochs=6`)"}


def test_the_generic_remedies_table_is_the_ledger_s():
    """docs/sim-to-real.md's table of generic remedies and the data's dose: the ledger's profile
    (results/sim2real/32-true) and results/heldout/sim2real-32-true-epyc-avx512, every cell,
    each one's rule written before its runs, and the rule's verdict."""
    import csv
    import re

    folder = LEDGER / "heldout" / "sim2real-32-true-epyc-avx512"
    doc = (REPO / "docs" / "sim-to-real.md").read_text().split("**Generic remedies and the data's dose", 1)[1]

    def join(values, fmt):
        return " / ".join(format(v, fmt) for v in values)

    def row(name):
        return re.search(rf"^\| {re.escape(name)} \| (.*) \|$", doc, re.M)[1].split(" | ")

    def shared(runs):
        return ", ".join(f"{r['right']}/4" for r in runs), join((r["mean_p_true"] for r in runs), ".2f")

    def sensed(stem):
        runs = [json.loads((folder / "sensed" / f"{stem}_seed={s}.json").read_text()) for s in range(3)]
        assert all(r["seed"] == s and "fp32" in r["machine"] for s, r in enumerate(runs))
        return f"{np.mean([r['accuracy'] for r in runs]):.1f} %"

    profile, ledger_shared = [], []
    for p in SIM2REAL:
        profile.append(json.loads((p / "sim2real" / "heldout.json").read_text()))
        rows = list(csv.DictReader(open(p / "sim2real" / "eval.csv")))
        ledger_shared.append({"right": sum(int(r["correct"]) for r in rows),
                              "mean_p_true": np.mean([float(r[f"p_{r['label']}"]) for r in rows])})
    fold0 = [json.loads((p / "sim2real" / "vgg" / "depth" / "fold=0" / "metrics.json").read_text())["total"]
             for p in SIM2REAL]
    table = [("the profile (the ledger's `sim2real` rows)", profile, ledger_shared, fold0, sensed("profile"))]
    spread = np.ptp([r["accuracy"] for r in profile])
    for stem, name in REMEDIES.items():
        runs = [json.loads((folder / f"{stem}_seed={s}.json").read_text()) for s in range(3)]
        assert all(r["seed"] == s and "fp32" in r["machine"] for s, r in enumerate(runs))
        assert (folder / f"RULE_{stem}.md").exists(), stem
        table.append((name, runs, [r["shared_scans"] for r in runs], [r["synthetic_fold0"] for r in runs],
                      sensed(stem)))
        # the rule: a held-out gain above the profile's spread, or it is not taken
        assert np.mean([r["accuracy"] for r in runs]) <= np.mean([r["accuracy"] for r in profile]) + spread
    for name, runs, share, synthetic, five in table:
        assert row(name) == [join((r["accuracy"] for r in runs), ".2f") + " %",
                             f"{np.mean([r['accuracy'] for r in runs]):.2f}",
                             join((r["wrong_confident"] for r in runs), "d"),
                             join((r["ece"] for r in runs), ".3f"), five, *shared(share),
                             join(synthetic, ".2f") + " %"], name
    assert "None is taken: the held-out world, the judge, sees no gain" in doc.split("\n\n**", 1)[0]


def test_the_real_and_simulated_statistics_table_is_the_ledger_s():
    """docs/sim-to-real.md's per-category statistics of real and simulated scans, from
    results/realism/real_places_geometry.json (``realism labels=``'s JSON)."""
    import re

    rows = json.loads((REPO / "results" / "realism" / "real_places_geometry.json").read_text())
    doc = (REPO / "docs" / "sim-to-real.md").read_text()
    doc = doc.split("**Real and simulated scans, by statistics.**", 1)[1]
    table = [line[2:].rstrip(" |").split(" | ") for line in doc.splitlines()
             if line.startswith("| ") and "---" not in line][1:]

    def cells(stats: list[dict]) -> list[str]:
        def join(values, fmt):
            return " / ".join(format(v, fmt) for v in values)

        ranges = [s["ranges"] for s in stats]
        return [join([s["missing"] for s in stats], ".3f"), join([s["sky"] for s in stats], ".2f"),
                join([s["ground"] for s in stats], ".2f"), join([r[0] for r in ranges], ".2f"),
                join([r[1] for r in ranges], ".2f"), join([r[2] for r in ranges], ".2f"),
                join([r[3] + r[4] for r in ranges], ".2f")]

    reals = [t for t in table if not t[0].startswith("—")]
    assert len(reals) == len(rows)
    for t, r in zip(reals, rows):
        assert t[1:8] == cells([r["real"]]), r["scan"]
    simulated = [t for t in table if t[0].startswith("—")]
    by_category = {r["category"]: r for r in rows}  # a category's simulated scans are its rows'
    for t, category in zip(simulated, ("parking_in", "urban", "residential")):
        r = by_category[category]
        assert t[1:8] == cells([r["embedded"], r["heldout"]]), category
        maes = re.findall(r"\d\.\d{3}", t[8])
        assert f"{r['embedded']['row_mae']:.3f}" in maes and f"{r['heldout']['row_mae']:.3f}" in maes


def test_the_calibration_study_table_is_the_ledger_s():
    """docs/sim-to-real.md's Mahalanobis and temperature figures, from
    results/heldout/sim2real-32-true-epyc/calibration_study.json."""
    import re

    study = json.loads((REPO / "results" / "heldout" / "sim2real-32-true-epyc" /
                        "calibration_study.json").read_text())
    doc = (REPO / "docs" / "sim-to-real.md").read_text().split("**Two more confidence remedies", 1)[1]

    def row(start: str) -> str:
        return re.search(rf"^\| {re.escape(start)}.* \| (.*) \|$", doc, re.M)[1]

    def joined(values, fmt=".3f"):
        return " / ".join(format(v, fmt) for v in values)

    auroc = {k: joined(r["auroc_wrong"][k] for r in study) for k in study[0]["auroc_wrong"]}
    assert row("AUROC for wrong answers: `ood`") == auroc["normalised_entropy"]
    assert row("AUROC for wrong answers: Mahalanobis") == auroc["mahalanobis"]
    assert row("expected calibration error, T = 1") == joined(r["ece"]["T=1"] for r in study)
    assert row("ECE, temperature fitted on the embedded") == joined(r["ece"]["embedded_test"] for r in study)
    assert row("ECE, temperature fitted on the held-out") == joined(r["ece"]["heldout_seed1"] for r in study)
    assert f"T {joined(r['temperature']['embedded_test'] for r in study)}" in doc
    assert f"T {joined(r['temperature']['heldout_seed1'] for r in study)}" in doc


def test_the_rehearsal_table_is_the_ledger_s():
    """docs/sim-to-real.md's leave-one-out fine-tuning table, from
    results/rehearsal/loo-sim2real-32-true-epyc.json (scripts/rehearsal_loo.py's JSON), and the
    claim it makes: at the worked example's share, at least zero-shot on every seed."""
    import re

    runs = json.loads((REPO / "results" / "rehearsal" / "loo-sim2real-32-true-epyc.json").read_text())
    doc = (REPO / "docs" / "sim-to-real.md").read_text()
    doc = doc.split("**Fine-tuning on a handful of real scans", 1)[1]

    def cell(scans: list[dict]) -> str:
        mean = sum(s["p_true"] for s in scans) / len(scans)
        return f"{sum(s['right'] for s in scans)}/{len(scans)} ({mean:.3f})"

    for name, key in (("none (zero-shot, predict)", "zero_shot"),
                      ("the real scans alone (`data.mix_synthetic=0`)", "mix=0"),
                      ("`data.mix_synthetic=0.5`", "mix=0.5"), ("`data.mix_synthetic=0.75`", "mix=0.75"),
                      ("`data.mix_synthetic=0.9`", "mix=0.9")):
        row = re.search(rf"^\| {re.escape(name)} \| (.*) \|$", doc, re.M)[1].replace("**", "").split(" | ")
        assert row == [cell(r[key]) for r in runs], name
    for r in runs:  # the worked example's share: never below zero-shot
        zero, chosen = r["zero_shot"], r["mix=0.9"]
        assert sum(s["right"] for s in chosen) >= sum(s["right"] for s in zero)
        assert sum(s["p_true"] for s in chosen) >= sum(s["p_true"] for s in zero)
    # the profile's models since 2026-12-25, and the same claim
    runs = json.loads((REPO / "results" / "rehearsal" / "loo-sim2real-32-true-epyc-avx512.json").read_text())
    for name, key in (("none (zero-shot)", "zero_shot"), ("the real scans alone (mix 0)", "mix=0"),
                      ("rehearsal (mix 0.9)", "mix=0.9")):
        row = re.search(rf"^\| {re.escape(name)} \| (.*) \|$", doc, re.M)[1].split(" | ")
        assert row == [cell(r[key]) for r in runs], name
    for r in runs:
        assert sum(s["right"] for s in r["mix=0.9"]) >= sum(s["right"] for s in r["zero_shot"])
        assert sum(s["p_true"] for s in r["mix=0.9"]) >= sum(s["p_true"] for s in r["zero_shot"])
    text = (REPO / "docs" / "real-data.md").read_text()
    assert text.count("data.mix_synthetic=0.9") >= 2  # both worked examples use it


@pytest.mark.parametrize("table", ["unimodal", "table3"])
def test_the_ledger_s_runs_count_as_done_under_today_s_config(table):
    """An option added after a run was kept must key it, at its off value, as before it existed
    (resume.LATER_OPTIONS): one forgotten and ``reproduce`` trains the whole ledger again."""
    from mpo_lightning import reproduce

    root = LEDGER / "32-true"
    common = ["experiment=quick", f"experiment_name={table}_quick", f"paths.output_root={root}",
              "data=synthetic"]
    runs = reproduce.plan(table, common, list(range(10)), ["trainer.precision=32-true"])
    undone = [str(Path(r["cfg"].run_dir).relative_to(root)) for r in runs if not r["done"]]
    assert runs and not undone, f"{len(undone)} ledger runs train again, first: {undone[:3]}"


@pytest.mark.parametrize("seed", sorted(int(p.name.split("=")[1]) for p in
                                        (LEDGER / "sim2real" / "32-true").glob("seed=*")))
def test_the_ledger_s_sim2real_runs_count_as_done_under_today_s_config(seed):
    """Trained while ``data.world`` was keyed at its off value too (resume.KEYED_FOR_A_WHILE)."""
    from mpo_lightning.runs.config import compose_train
    from mpo_lightning.runs.resume import config_keys, finished_metrics
    from mpo_lightning.sim2real import train_overrides

    root = LEDGER / "sim2real" / "32-true" / f"seed={seed}"
    cfg = compose_train(train_overrides(root, [f"seed={seed}", "trainer.precision=32-true"]))
    assert finished_metrics(Path(cfg.run_dir), config_keys(cfg)) is not None, cfg.run_dir


def test_the_gate_s_pooled_auroc_is_the_ledger_s():
    """docs/models.md's pooled AUROC of w_r on world 0 (scripts/gate_pooled.py's JSON): the
    default and the paper's gate over all folds' pairs, fold 3's share, and the rest; each
    fold's AUROC as the ledger's run recorded it."""
    folder = LEDGER / "gate_study" / "world-0"
    doc = (REPO / "docs" / "models.md").read_text().split("**How sure a fold's AUROC is**", 1)[1]
    doc = " ".join(doc.split("\n**", 1)[0].split())
    default, paper = (json.loads((folder / f"pooled_{n}.json").read_text())
                      for n in ("adaptive_fusion", "paper_gate"))
    runs = LEDGER / "32-true" / "table3_quick" / "adaptive_fusion" / "both"
    for name, fold in default["folds"].items():
        recorded = json.loads((runs / name / "metrics.json").read_text())["gate"]["test"]
        recorded = recorded["auroc_w_reflectance"]
        assert (fold["auroc"] is None) == (recorded is None)
        assert fold["auroc"] is None or abs(fold["auroc"] - recorded) < 1e-4, name
    for name, interval in (("fold=2", "fold 2: {:.2f}–{:.2f}"), ("fold=5", "fold 5: {:.2f}–{:.2f}"),
                           ("fold=0", "fold 0: {:.2f}–{:.2f}")):
        assert interval.format(*default["folds"][name]["interval_90"]) in doc
    pooled = default["pooled"]
    assert f"all {pooled['pairs_within_folds']} pairs" in doc
    assert f"**{pooled['auroc_within_folds']:.3f}**" in doc
    assert f"**{paper['pooled']['auroc_within_folds']:.3f}**" in doc
    three = default["folds"]["fold=3"]
    n3 = three["reflectance_right"] * (three["scans"] - three["reflectance_right"])
    rest = (pooled["auroc_within_folds"] * pooled["pairs_within_folds"] - three["auroc"] * n3) / (
        pooled["pairs_within_folds"] - n3)
    assert f"fold 3's ({n3}, where it has {three['auroc']:.2f})" in doc
    assert f"without it the default gate has {rest:.2f}" in doc


ADABN = LEDGER / "heldout" / "sim2real-32-true-epyc-avx512"
ADABN_ROWS = {"none": "none (the profile)", "1": "1", "2": "2", "conv": "conv (predict's default)"}


def _adabn_study(name: str, doc: str, layers=("none", "conv")) -> dict:
    """scripts/adabn_study.py's JSON ``name``, its table in ``doc`` checked cell by cell (the
    held-out world per seed and their mean, wrong answers above p 0.8, calibration error)."""
    import re

    study = json.loads((ADABN / name).read_text())
    for k in layers:
        runs = [m[k] for m in study["models"]]
        cells = re.search(rf"^\| {re.escape(ADABN_ROWS[k])} \| (.*) \|$", doc, re.M)[1].split(" | ")
        assert cells == [" / ".join(f"{r['accuracy']:.2f}" for r in runs) + " %",
                         f"{np.mean([r['accuracy'] for r in runs]):.2f}",
                         " / ".join(f"{r['wrong_confident']:d}" for r in runs),
                         " / ".join(f"{r['ece']:.3f}" for r in runs)], (name, k)
    return study


def test_the_adabn_table_is_the_ledger_s():
    """docs/sim-to-real.md's batch norm re-estimated on the held-out world's seed 1: every cell
    from scripts/adabn_study.py's JSON, its unadapted row the ledger's profile, and the rule."""
    doc = (REPO / "docs" / "sim-to-real.md").read_text()
    doc = doc.split("**Batch norm re-estimated on an unseen", 1)[1]
    profile = [json.loads((p / "sim2real" / "heldout.json").read_text()) for p in SIM2REAL]
    study = _adabn_study("adabn_study.json", doc, ("none", "1", "2", "conv"))
    assert [m["none"]["accuracy"] for m in study["models"]] == [p["accuracy"] for p in profile]
    spread = np.ptp([p["accuracy"] for p in profile])
    assert study["mean"]["conv"] <= np.mean([p["accuracy"] for p in profile]) + spread  # "not taken"
    assert "it is not taken" in doc.split("\n\n**", 1)[0]


def test_the_adabn_vlp16_table_is_the_ledger_s():
    """docs/sim-to-real.md's AdaBN on VLP-16 scans: every cell from the study's JSON, and the
    rule's verdict (the adapted mean above the unadapted one by more than its spread); then
    its check on OS1-128 scans and the loss the text states."""
    doc = (REPO / "docs" / "sim-to-real.md").read_text()
    doc = doc.split("**A sensor no model here trained with", 1)[1]
    study = _adabn_study("adabn_vlp16_study.json", doc.split("Checked on a second such sensor", 1)[0])
    assert study["sensing"] == {"sensors": ["vlp16"]}
    plain = [m["none"]["accuracy"] for m in study["models"]]
    gain = study["mean"]["conv"] - study["mean"]["none"]
    assert gain > np.ptp(plain)  # the rule: taken
    assert f"+{gain:.2f} points against a spread of {np.ptp(plain):.2f}: **taken**" in " ".join(doc.split())
    table = doc.split("Checked on a second such sensor", 1)[1]
    check = _adabn_study("adabn_os1-128_study.json", table)
    assert check["sensing"] == {"sensors": ["os1-128"]}
    loss = check["mean"]["none"] - check["mean"]["conv"]
    assert loss > 0 and f"adapting loses {loss:.1f} points" in " ".join(table.split())
