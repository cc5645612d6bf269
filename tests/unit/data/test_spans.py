"""A robot's own drive labelled by time span (``data=recordings data.labels=<csv>``): spans
become sets of their category, rotations outside every span are skipped and counted, a fold
tests on whole spans, and a bad row is refused naming the CSV's line."""

from __future__ import annotations

import dataclasses
import json
import shlex
import shutil
import subprocess
import sys

import numpy as np
import pytest

from mpo_lightning.core.errors import ConfigError, DatasetError
from tests.conftest import REPO, real_file

PARENT = REPO / "tests" / "fixtures" / "vgg_w0.0625_e9bf703.ckpt"  # a tiny simulator model
# the shared pcap's five rotations (~0.086 s apart), twice: ten rotations over 0-0.77 s
SPANS = ("drive.bag,0.05,0.25,coast\n"      # rotations 1, 2
         "drive.bag,0.25,0.50,forest\n"     # 3, 4, 5
         "drive.bag,0.50,0.80,coast\n")     # 6, 7, 8, 9; rotation 0 lies outside every span


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    from mpo_lightning.data.recordings import read_sequence, write_bag

    root = tmp_path_factory.mktemp("drive")
    turns = list(read_sequence(real_file("hdl32e_road.pcap")))
    t0, period = turns[0].timestamp, turns[1].timestamp - turns[0].timestamp
    twice = [dataclasses.replace(s, timestamp=t0 + period * k) for k, s in enumerate(turns + turns)]
    write_bag(root / "drive.bag", twice)
    (root / "spans.csv").write_text("recording,start_s,end_s,category\n" + SPANS)
    return root


def test_each_span_is_a_set_of_its_category_and_the_rest_is_counted(drive, tmp_path):
    from mpo_lightning.data.cache import load_cache
    from mpo_lightning.data.datamodule import MPODataModule

    dm = MPODataModule(source="recordings", labels=str(drive / "spans.csv"), cache_dir=str(tmp_path),
                       val_split="none", fold=0, workers=1)
    dm.prepare_data()
    cache = load_cache(dm.cache_path)
    meta = json.loads((dm.cache_path / "meta.json").read_text())
    assert [s["rotations"] for s in meta["spans"]] == [2, 3, 4] and meta["outside_spans"] == 1
    assert [(s["category"], s["set"], s["set_index"]) for s in meta["spans"]] == [
        ("coast", "drive.bag#0", 0), ("forest", "drive.bag#1", 0), ("coast", "drive.bag#2", 1)]
    names = np.array(["coast", "forest", "parking_in", "parking_out", "residential", "urban"])
    got = sorted(zip(names[cache.category], cache.set, [s.rsplit("#", 1)[1] for s in cache.source]))
    assert got == sorted([("coast", 0, "1"), ("coast", 0, "2"), ("forest", 0, "3"), ("forest", 0, "4"),
                          ("forest", 0, "5"), *(("coast", 1, str(k)) for k in range(6, 10))])
    dm.setup()
    assert dm.counts == {"train": 4, "val": 0, "test": 5}  # fold 0: spans 0 and 1, whole


def _worked_example() -> list[list[str]]:
    """The commands of docs/real-data.md's "Your own robot's places", as a user copies them."""
    text = (REPO / "docs" / "real-data.md").read_text()
    block = text.split("## Your own robot's places", 1)[1].split("```", 2)[1]
    lines = block.replace("\\\n", " ").splitlines()
    return [shlex.split(line) for line in lines if line.startswith("python -m mpo_lightning.")]


@pytest.mark.e2e
def test_the_docs_worked_example_runs_as_written_and_tests_whole_spans(drive, cache_dir, tmp_path):
    """The page's three commands, in a folder holding what they name (``drive.bag``: the shared
    pcap's rotations; ``sim2real/model.ckpt``: a tiny simulator model): predict along the drive,
    a draft of the spans, then, with the spans corrected by hand, the 2-fold sweep from the
    simulator model (only the tiny sizes added to its command line)."""
    from tests.helpers import NO_TEST_FIGURES, assert_picture, run_train

    commands = _worked_example()
    assert [c[2] for c in commands] == ["mpo_lightning.predict", "mpo_lightning.draft_spans",
                                        "mpo_lightning.train"]
    shutil.copy2(drive / "drive.bag", tmp_path / "drive.bag")
    (tmp_path / "sim2real").mkdir()
    shutil.copy2(PARENT, tmp_path / "sim2real" / "model.ckpt")
    for cmd in commands[:2]:
        r = subprocess.run([sys.executable, *cmd[1:]], cwd=tmp_path, capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, f"{' '.join(cmd)}: {r.stderr[-2000:]}"
    assert len((tmp_path / "drive.csv").read_text().splitlines()) == 1 + 10  # a row per rotation
    assert_picture(tmp_path / "drive_drive_bag_timeline.png", wide=True)  # the figure it names
    draft = (tmp_path / "spans.csv").read_text().splitlines()
    assert draft[0] == "recording,start_stamp,end_stamp,category" and len(draft) >= 2
    # checked by eye and corrected: the drive's true places, by hand
    (tmp_path / "spans.csv").write_text("recording,start_s,end_s,category\n" + SPANS)
    train = commands[2]
    assert train[3] == "-m"
    r = run_train(*train[4:], "model_width=0.0625", "data.batch_size=4", *NO_TEST_FIGURES,
                  cache_dir=cache_dir, output_root=tmp_path, multirun=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    m = [json.loads((tmp_path / "default" / "vgg" / "depth" / f"fold={k}" / "metrics.json").read_text())
         for k in (0, 1)]
    assert [x["n_test"] for x in m] == [5, 4] and [x["n_train"] for x in m] == [4, 5]
    # fold 0 tests the first coast span and the forest span, fold 1 the second coast span
    assert [sum(row) for row in m[0]["confusion"]][:2] == [2, 3]
    assert [sum(row) for row in m[1]["confusion"]][:2] == [4, 0]
    assert all(x["init_from"]["path"] == str((tmp_path / "sim2real" / "model.ckpt").resolve()) for x in m)
    # rehearsed from the parent's own training data: the tiny world the session has simulated
    assert all(x["config"]["data"]["rehearse"]["preset"] == "tiny" for x in m)


@pytest.mark.parametrize("rows, error, match", [
    ("drive.bag,0.1,0.3,coast\ndrive.bag,0.2,0.4,forest\n", ConfigError,
     r"spans.csv:3: overlaps the span of line 2 \(0.1-0.3 s\) in drive.bag"),
    ("drive.bag,0.1,0.3,beach\n", ConfigError, r"spans.csv:2: category 'beach' is not one of"),
    ("drive.bag,0.3,0.1,coast\n", ConfigError, r"spans.csv:2: the span ends \(0.1\) before it starts"),
    ("nowhere.bag,0.1,0.3,coast\n", DatasetError, r"spans.csv:2: recording nowhere.bag not found"),
    ("drive.bag,0.1,0.3,coast\ndrive.bag,5,9,urban\n", DatasetError,
     r"spans.csv:3: the span 5-9 s holds no rotation of drive.bag, whose rotations run 0-0.77\d s"),
])
def test_a_bad_span_is_refused_naming_its_line(drive, tmp_path, rows, error, match):
    from mpo_lightning.data.datamodule import MPODataModule

    (drive / "bad").mkdir(exist_ok=True)
    csv = drive / "bad" / "spans.csv"
    csv.write_text("recording,start_s,end_s,category\n" + rows.replace("drive.bag", "../drive.bag")
                   .replace("nowhere.bag", "../nowhere.bag"))
    with pytest.raises(error, match=match.replace("drive.bag", r"(\.\./)?drive.bag")
                       .replace("nowhere.bag", r"\.\./nowhere.bag")):
        dm = MPODataModule(source="recordings", labels=str(csv), cache_dir=str(tmp_path), workers=1)
        dm.prepare_data()
    assert not any(p.name.endswith(".partial") or (p / "meta.json").exists()
                   for p in tmp_path.iterdir())  # nothing half-written


def test_a_draft_joins_runs_of_one_category_and_absorbs_short_ones():
    from mpo_lightning.draft_spans import draft

    t = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
    cats = ["coast"] * 3 + ["urban"] + ["forest"] * 4  # a 0 s flicker of urban inside
    spans = draft(list(zip(t, cats)), min_s=0.15)
    assert [c for *_, c in spans] == ["coast", "forest"]
    assert spans[0][0] == pytest.approx(-0.05) and spans[-1][1] == pytest.approx(0.75)
    assert spans[0][1] == pytest.approx(0.35)  # halfway between its last rotation and the next run's
    assert [c for *_, c in draft(list(zip(t, cats)), min_s=0)] == ["coast", "urban", "forest"]


def test_a_drafted_labels_csv_ingests_as_predict_saw_the_drive(drive, tmp_path):
    from mpo_lightning.data.cache import load_cache
    from mpo_lightning.data.datamodule import MPODataModule
    from mpo_lightning.data.recordings import read_sequence
    from mpo_lightning.draft_spans import main

    stamps = [s.timestamp for s in read_sequence(drive / "drive.bag")]
    seen = ["forest"] * 4 + ["coast"] * 6  # what a model said of rotations 0-3 and 4-9
    rows = [f"{drive / 'drive.bag'}#{k},{t},{c},\n" for k, (t, c) in enumerate(zip(stamps, seen))]
    predictions = tmp_path / "drive.csv"
    predictions.write_text("file,time,category,category_smoothed\n" + "".join(rows))
    out = tmp_path / "labels" / "spans.csv"
    assert main([f"predictions={predictions}", f"out={out}", "min_s=0"]) == 0
    assert out.read_text().splitlines()[0] == "recording,start_stamp,end_stamp,category"
    dm = MPODataModule(source="recordings", labels=str(out), cache_dir=str(tmp_path / "c"),
                       val_split="none", fold=0, workers=1)
    dm.prepare_data()
    meta = json.loads((dm.cache_path / "meta.json").read_text())
    assert [(s["category"], s["rotations"]) for s in meta["spans"]] == [("forest", 4), ("coast", 6)]
    assert meta["outside_spans"] == 0 and len(load_cache(dm.cache_path).category) == 10


def test_a_draft_refuses_what_is_not_predicts_rows_of_a_recording(tmp_path):
    from mpo_lightning.draft_spans import write_draft

    bad = tmp_path / "p.csv"
    bad.write_text("file,category\na.pcd,coast\n")
    with pytest.raises(ConfigError, match="p.csv: not predict's CSV .no time column"):
        write_draft(bad, tmp_path / "s.csv")
    bad.write_text("file,time,category\na.pcd,,coast\n")
    with pytest.raises(DatasetError, match="p.csv: no rotation of a recording"):
        write_draft(bad, tmp_path / "s.csv")
    bad.write_text("file,time,category\nmissing.bag#0,1.0,coast\n")
    with pytest.raises(DatasetError, match=r"p.csv:2: recording missing.bag not found"):
        write_draft(bad, tmp_path / "s.csv")
    assert not (tmp_path / "s.csv").exists()
