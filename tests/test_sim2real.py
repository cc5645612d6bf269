"""Sim-to-real: scoring a model on labelled real scans (``predict labels=``), each read with
its own sensor."""

from __future__ import annotations

import csv
import shutil

import numpy as np
import pytest

from mpo_lightning import CATEGORIES
from mpo_lightning.core.errors import ConfigError, ScanError
from tests.conftest import REPO, real_file

CKPT = REPO / "tests" / "fixtures" / "vgg_w0.0625_e9bf703.ckpt"


@pytest.fixture(scope="module")
def labelled(tmp_path_factory):
    """Six simulated scans written as .pcd, one per category, and a labels CSV naming them
    with paths relative to it (two labelled wrongly on purpose: their rows can't be correct)."""
    from mpo_lightning.data.synthetic.generate import write_pcd
    from mpo_lightning.data.synthetic.simulator import simulate_scan

    root = tmp_path_factory.mktemp("labelled")
    (root / "scans").mkdir()
    rows = []
    for i, c in enumerate(CATEGORIES):
        write_pcd(root / "scans" / f"{c}.pcd", simulate_scan(c, 0, i))
        rows.append((f"scans/{c}.pcd", c))
    (root / "labels.csv").write_text("file,category\n" + "".join(f"{f},{c}\n" for f, c in rows))
    return root


def _predict(*args: str):
    from mpo_lightning.predict import predict

    return predict([f"ckpt={CKPT}", "precision=32", *args])


def test_labels_score_the_model_and_each_row_says_whether_it_is_right(labelled, tmp_path, capsys):
    out = tmp_path / "eval.csv"
    rows = _predict(f"labels={labelled / 'labels.csv'}", f"out={out}")  # input: the CSV's files
    written = list(csv.DictReader(out.open()))
    assert len(written) == 6 and list(written[0])[:4] == ["file", "category", "label", "correct"]
    assert [r["label"] for r in written] == list(CATEGORIES)
    for r in written:
        assert r["correct"] == str(int(r["category"] == r["label"]))
    n_right = sum(r["category"] == r["label"] for r in rows)
    p_true = np.mean([float(r[f"p_{r['label']}"]) for r in written])
    printed = capsys.readouterr().out
    assert f"accuracy {n_right}/6 ({100 * n_right / 6:.1f} %); mean p(true) {p_true:.3f}" in printed
    # the confusion matrix: one row per true category, its counts summing to one scan each
    matrix = [p for p in map(str.split, printed.splitlines())
              if len(p) == 7 and p[0] in CATEGORIES and p[1].isdigit()]
    assert [m[0] for m in matrix] == list(CATEGORIES)
    assert all(sum(map(int, m[1:])) == 1 for m in matrix)
    for m, r in zip(matrix, written):  # the 1 sits in the predicted category's column
        assert int(m[1 + CATEGORIES.index(r["category"])]) == 1


def test_an_input_the_labels_do_not_name_is_predicted_but_not_scored(labelled, tmp_path, capsys):
    extra = tmp_path / "more"
    shutil.copytree(labelled / "scans", extra)
    (tmp_path / "labels.csv").write_text("file,category\nmore/coast.pcd,coast\n")
    rows = _predict(f"input={extra}", f"labels={tmp_path / 'labels.csv'}", f"out={tmp_path / 'o.csv'}")
    assert len(rows) == 6 and [r["label"] for r in rows].count("") == 5
    assert "labelled scans: 1 of 6" in capsys.readouterr().out


@pytest.mark.parametrize("row, match, error", [
    ("scans/coast.pcd,beach", r"labels.csv:3: category 'beach' is not one of coast", ConfigError),
    ("scans/none.pcd,coast", r"labels.csv:3: scans/none.pcd not found", ScanError),
    ("scans/coast.pcd,coast,hdl99", r"labels.csv:3: sensor 'hdl99' is not a preset", ConfigError),
])
def test_a_bad_labels_row_is_refused_naming_its_line(labelled, tmp_path, row, match, error):
    bad = labelled / f"bad-{abs(hash(row))}.csv"
    bad.write_text(f"file,category,sensor\nscans/forest.pcd,forest,\n{row}\n")
    with pytest.raises(error, match=match.replace("labels.csv", bad.name)):
        _predict(f"labels={bad}", f"out={tmp_path / 'o.csv'}")
    assert not (tmp_path / "o.csv").exists()


def test_each_scan_is_read_with_the_sensor_its_row_names(tmp_path):
    """An HDL-64E scan read as one: 64 rings over +2 .. -24.3 deg, not the HDL-32E's 32
    over +10.7 .. -30.7 deg (the checkpoint's own sensor)."""
    from mpo_lightning.data.inputs import read_input
    from mpo_lightning.data.sensors import make_sensor
    from mpo_lightning.models.inference import load_model

    kitti = real_file("kitti_seq00_000000.bin")
    shutil.copy(kitti, tmp_path / "k.bin")
    (tmp_path / "as64.csv").write_text("file,category,sensor\nk.bin,residential,hdl64e\n")
    (tmp_path / "as32.csv").write_text("file,category\nk.bin,residential\n")
    a = _predict(f"labels={tmp_path / 'as64.csv'}", f"out={tmp_path / 'a.csv'}")[0]
    b = _predict(f"labels={tmp_path / 'as32.csv'}", f"out={tmp_path / 'b.csv'}")[0]
    c = _predict(f"labels={tmp_path / 'as32.csv'}", "sensor=hdl64e", f"out={tmp_path / 'c.csv'}")[0]
    probs = [np.array([r[f"p_{k}"] for k in CATEGORIES]) for r in (a, b, c)]
    assert not np.allclose(probs[0], probs[1]) and np.allclose(probs[0], probs[2])
    hp = load_model(CKPT)[1]
    as64 = read_input(kitti, hp, make_sensor("hdl64e"))[0].numpy()
    as32 = read_input(kitti, hp, make_sensor("hdl32e"))[0].numpy()
    # read as an HDL-32E, the rows above the HDL-64E's top beam (+2 deg) are empty
    assert (as32[:6] > 0).mean() < 0.05 and (as64[:6] > 0).mean() > 0.8
