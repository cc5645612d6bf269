"""The Python API (docs/api.md) on the shared real scans: the README's snippet as written,
and the API and the commands giving the same answers."""

import csv
import json

import numpy as np
import pytest
import torch

import mpo_lightning as mpo
from mpo_lightning.core.errors import ConfigError, ScanError
from mpo_lightning.predict import predict
from tests.conftest import real_file
from tests.helpers import FIXTURES, REPO

FIXTURE = FIXTURES / "vgg_w0.0625_e9bf703.ckpt"
SCANS = ("nuscenes_n015_lidar_top.pcd.bin", "kitti_seq00_000000.bin", "hdl32e_indoor.pcd")


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_the_readme_snippet_runs_as_written(cache_dir, tmp_path, monkeypatch):
    """The README's Python block, executed as it stands, in a folder where its file names are
    the fixture model and the shared real scans (a nuScenes HDL-32E frame, a Velodyne pcap).
    The fixture trained on the tiny synthetic MPO of seed 0 in a folder of another machine:
    its copy here points at this session's (the same data), for the int8 calibration."""
    ckpt = torch.load(FIXTURE, map_location="cpu", weights_only=False)  # our own fixture
    ckpt["datamodule_hyper_parameters"]["cache_dir"] = str(cache_dir)
    torch.save(ckpt, tmp_path / "model.ckpt")
    for name, target in (("frame.pcd.bin", real_file("nuscenes_n015_lidar_top.pcd.bin")),
                         ("drive.pcap", real_file("hdl32e_road.pcap"))):
        (tmp_path / name).symlink_to(target)
    readme = (REPO / "README.md").read_text()
    snippet = readme.split("```python\n", 1)[1].split("```", 1)[0]
    assert "mpo.load_model" in snippet and "mpo.export" in snippet
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(snippet, "README.md", "exec"), ns)

    pred, preds, cam, scan = ns["pred"], ns["preds"], ns["cam"], ns["scan"]
    assert pred.category in mpo.CATEGORIES and pred.confidence == max(pred.probabilities.values())
    assert sum(pred.probabilities.values()) == pytest.approx(1, abs=1e-4)
    assert len(preds) > 1 and all(r["file"].startswith("drive.pcap#") for r in preds)
    assert all(r["category_smoothed"] in mpo.CATEGORIES for r in preds)
    assert cam["predicted"] == pred.category and cam["projection"]["input_sensor"] == "hdl32e"
    assert np.array(cam["maps"][""]).ndim == 2
    int8 = mpo.load_model("m.onnx")  # what it wrote reads back, and says it is int8
    assert int8.predict(scan).category == pred.category
    import onnx
    meta = {p.key: p.value for p in onnx.load("m.onnx").metadata_props}
    assert meta["precision"] == "int8" and meta["checked"] == "true"


def test_predict_many_is_predicts_csv(tmp_path):
    """``predict``'s CSV and ``predict_many``'s rows, for the same real scans and labels: the
    same rows, column for column (the CSV holds them as text)."""
    files = [real_file(name) for name in SCANS]
    labels = tmp_path / "labels.csv"
    labels.write_text("file,category\n" + "".join(f"{f},urban\n" for f in files[:2]))
    out = tmp_path / "p.csv"
    predict([f"ckpt={FIXTURE}", f"input={files[0].parent}/*.pc*", f"labels={labels}", f"out={out}",
             "precision=32"])
    with out.open() as fh:
        written = list(csv.DictReader(fh))
    rows = mpo.load_model(FIXTURE, precision="32").predict_many(f"{files[0].parent}/*.pc*", labels=labels)
    assert [{k: str(v) for k, v in r.items()} for r in rows] == written
    assert {r["label"] for r in rows} == {"urban", ""} and len(rows) >= 2


def test_predict_one_scan_is_its_row_and_onnx_agrees(tmp_path):
    model = mpo.load_model(FIXTURE, precision="32")
    files = [real_file(name) for name in SCANS]
    rows = {r["file"]: r for r in model.predict_many(files)}
    report = mpo.export(model, tmp_path / "m.onnx")
    onnx = mpo.load_model(tmp_path / "m.onnx")
    assert report["max_abs_diff"] <= 1e-4 and json.dumps(report)  # the figures, as JSON
    for f in files:
        one = model.predict(mpo.read_scan(f))
        assert one.probabilities == pytest.approx(
            {c: rows[str(f)][f"p_{c}"] for c in model.classes}, abs=1e-5)
        assert onnx.predict(f).probabilities == pytest.approx(one.probabilities, abs=1e-4)


def test_a_scan_read_on_another_sensor_is_projected_on_it():
    """``read_scan(..., sensor=)`` is the sensor the model sees: an HDL-64E scan read as one
    gives other inputs than read on the model's own HDL-32E."""
    kitti = real_file("kitti_seq00_000000.bin")
    hp = mpo.load_model(FIXTURE, precision="32").hp
    own, as_64 = mpo.read_scan(kitti).input_for(hp), mpo.read_scan(kitti, sensor="hdl64e").input_for(hp)
    assert own.shape == as_64.shape and not np.allclose(own.numpy(), as_64.numpy())


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_what_the_api_cannot_read_it_refuses_naming_the_file(tmp_path):
    bad = tmp_path / "frame.pcd"
    bad.write_text("not a point cloud\n")
    with pytest.raises(ScanError, match="frame.pcd"):
        mpo.read_scan(bad)
    with pytest.raises(ConfigError, match="hdl32e_road.pcap: a recording"):
        mpo.read_scan(real_file("hdl32e_road.pcap"))
    with pytest.raises(ConfigError, match="no such preset"):
        mpo.read_scan(real_file("kitti_seq00_000000.bin"), sensor="hdl99")
    with pytest.raises(ConfigError, match="explain needs the checkpoint"):
        mpo.export(FIXTURE, tmp_path / "m.onnx")
        mpo.explain(mpo.load_model(tmp_path / "m.onnx"), real_file("kitti_seq00_000000.bin"))
