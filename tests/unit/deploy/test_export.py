"""ONNX export: the zoo's models in ONNX Runtime give PyTorch's probabilities."""

import importlib
import json
import re

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from mpo_lightning import CATEGORIES
from mpo_lightning.deploy.onnx import ExportError, Probabilities, export
from mpo_lightning.models import create
from tests.helpers import FIXTURES


def _model(name):
    torch.manual_seed(0)
    if name.startswith("adaptive_fusion"):  # +typicality: the gate leaned by fitted statistics
        from mpo_lightning.models import AdaptiveFusion
        from mpo_lightning.models.gate_data import member_outputs

        gate_input = name.split("@")[1] if "@" in name else "pool5"  # @: model.gate_input
        lean = 1.0 if name.endswith("+typicality") and gate_input == "pool5" else 0.0
        # +typicality: the pool5 gate with its lean and its weights shrunk (model.gate_shrink)
        net = AdaptiveFusion(create("vgg", width=0.125), create("vgg_hcc_rwmp", width=0.125),
                             gate_typicality=lean, gate_input=gate_input,
                             gate_shrink=0.5 if lean else 1.0)
        if net.typicality is not None:
            net.fit_typicality(member_outputs(net, torch.rand(160, 2, 32, 384), 32),
                               torch.arange(160) % 6)
        return net, "both"
    modality = "both" if name == "late_fusion" else "depth"
    return create(name, width=0.125, in_channels=2 if modality == "both" else 1), modality


@pytest.mark.parametrize("name", ["vgg", "vgg_hcc_rwmp", "late_fusion", "adaptive_fusion",
                                  "adaptive_fusion+typicality", "adaptive_fusion@probs+typicality"])
def test_export_matches_pytorch_in_onnxruntime(name, tmp_path):
    from tests.conftest import real_file

    net, modality = _model(name)
    hp = {"model_name": name.split("+")[0].split("@")[0], "class_names": list(CATEGORIES),
          "modality": modality}
    report = export(net, hp, tmp_path / "m.onnx", real_dir=real_file("sparse_mpo_depth_sample.npy").parent)
    # the real panorama (depth only) and a simulated scan of each category
    assert report["max_abs_diff"] <= 1e-4 and len(report["checked_on"]) == (7 if modality == "depth" else 6)
    assert "Pad" not in report["ops"]  # HCC's wrap is Slice + Concat, which every runtime has
    model = onnx.load(str(tmp_path / "m.onnx"))
    meta = {p.key: p.value for p in model.metadata_props}
    assert json.loads(meta["class_names"]) == list(CATEGORIES)
    layout = json.loads(meta["input_layout"])
    assert layout["shape"][1:] == [2 if modality == "both" else 1, 32, 384]
    # dynamic batch: 5 scans at once, against PyTorch
    x = torch.rand(5, layout["shape"][1], 32, 384)
    got = ort.InferenceSession(str(tmp_path / "m.onnx")).run(None, {"panorama": x.numpy()})[0]
    with torch.inference_mode():
        want = Probabilities(net.eval(), name.startswith("adaptive_fusion"))(x).numpy()
    np.testing.assert_allclose(got, want, atol=1e-4)
    np.testing.assert_allclose(got.sum(1), 1, atol=1e-5)


def test_a_mismatching_export_is_refused_and_not_written(tmp_path, monkeypatch):
    export_module = importlib.import_module("mpo_lightning.deploy.onnx")

    monkeypatch.setattr(export_module, "TOLERANCE", -1.0)  # no model can meet it
    net, modality = _model("vgg")
    with pytest.raises(ExportError, match=r"m.onnx: ONNX Runtime's probabilities differ"):
        export(net, {"model_name": "vgg", "class_names": list(CATEGORIES), "modality": modality},
               tmp_path / "m.onnx")
    assert not list(tmp_path.iterdir())


FIXTURE = FIXTURES / "vgg_w0.0625_e9bf703.ckpt"


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_int8_export_agrees_with_fp32_on_held_out_scans_and_predict_reads_it(cache_dir, tmp_path,
                                                                              capsys):
    """``quantize=int8 calib=<cache>``: calibrated on the fold's training scans, checked on its
    test scans (the same category as fp32 on >= 99 %), int8 weights, and read by predict as any
    exported model."""
    from mpo_lightning.data.datamodule import MPODataModule
    from mpo_lightning.export import main
    from mpo_lightning.predict import predict

    cache = cache_dir / "synthetic-tiny-seed0"
    fp32, int8 = tmp_path / "m32.onnx", tmp_path / "m8.onnx"
    assert main([f"ckpt={FIXTURE}", f"out={fp32}"]) == 0
    assert main([f"ckpt={FIXTURE}", f"out={int8}", "quantize=int8", f"calib={cache}", "calib_n=37",
                 "check_world=false"]) == 0
    said = capsys.readouterr().out
    # 37: no multiple of a batch size (the percentile calibrator needs batches of one size)
    recipe = "percentile 99.999, 8-bit weights, fp32 conv1 + classifier"  # the default recipe
    assert f"int8 ({recipe}), calibrated on 37 training scans" in said
    assert "checked on its 24 test scans" in said
    meta = {p.key: p.value for p in onnx.load(str(int8)).metadata_props}
    assert meta["precision"] == "int8" and json.loads(meta["class_names"]) == list(CATEGORIES)
    assert meta["quantization"] == recipe
    # fp32_layers= overrides the recipe's: every layer int8, and the metadata says so
    every = tmp_path / "every.onnx"
    assert main([f"ckpt={FIXTURE}", f"out={every}", "quantize=int8", f"calib={cache}", "calib_n=37",
                 "fp32_layers=none", "check_world=false"]) == 0
    meta = {p.key: p.value for p in onnx.load(str(every)).metadata_props}
    assert meta["quantization"] == "percentile 99.999, 8-bit weights, every layer int8"
    assert {n.op_type for n in onnx.load(str(int8)).graph.node} >= {"QuantizeLinear", "DequantizeLinear"}
    # an independent check on the same held-out scans: fold 0's test split of the tiny cache
    dm = MPODataModule(preset="tiny", cache_dir=str(cache_dir), fold=0, val_split="random")
    dm.setup()
    x = dm.tensors("test")[0].float().numpy()
    p32, p8 = (ort.InferenceSession(str(f), providers=["CPUExecutionProvider"]).run(None, {"panorama": x})[0]
               for f in (fp32, int8))
    assert (p32.argmax(1) == p8.argmax(1)).mean() >= 0.99 and np.abs(p32 - p8).max() < 0.2
    assert not np.array_equal(p32, p8)  # it is another model, not a copy of the fp32 one
    from mpo_lightning.data.synthetic.generate import write_pcd
    from mpo_lightning.data.synthetic.simulator import simulate_scan

    scan = tmp_path / "scan.pcd"
    write_pcd(scan, simulate_scan("forest", 0, 1))
    rows = {f.name: predict([f"ckpt={f}", f"input={scan}", f"out={tmp_path / (f.stem + '.csv')}"])[0]
            for f in (fp32, int8)}
    assert rows["m8.onnx"]["category"] == rows["m32.onnx"]["category"]


def _changing_int8(cache_dir):
    """A model whose answers vary from scan to scan (untrained: the fixture's answers do not),
    its hyper-parameters, and the fixture's fold: int8 calibrated on blank scans changes them."""
    from mpo_lightning.deploy.quantize import cache_scans, fold_data
    from mpo_lightning.models.inference import load_model

    _, hp = load_model(FIXTURE)
    calib, held, _ = cache_scans(fold_data(FIXTURE, cache_dir / "synthetic-tiny-seed0"), 16)
    torch.manual_seed(0)
    return create("vgg", width=0.125).eval(), hp, calib * 0, held


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_a_refused_int8_export_names_each_scan_whose_category_changed(cache_dir, tmp_path, caplog):
    """int8 calibrated on blank scans changes real answers: the refusal gives the share, the
    accuracy against the labels and the changed scans with fp32's and int8's answers; nothing
    is written. ``check=false`` writes the same model with a warning and says so in its
    metadata, and the refusal's scans are the ones whose category differs between the two."""
    from mpo_lightning.deploy.quantize import probabilities

    net, hp, blank, held = _changing_int8(cache_dir)
    out = tmp_path / "m8.onnx"
    with pytest.raises(ExportError) as refused:
        export(net, hp, out, int8=(blank, held, "blank scans"))
    said = str(refused.value)
    assert list(tmp_path.iterdir()) == []
    assert re.search(r"m8.onnx: int8 picks fp32's category on only [\d.]+% of 24 held-out scans "
                     r"\(< 99%\); right on [\d.]+% of them, fp32 on [\d.]+%; changed: ", said)
    with caplog.at_level("WARNING"):
        export(net, hp, out, check=False, int8=(blank, held, "blank scans"))
    assert "check=false: written without comparing" in caplog.text
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert meta["checked"] == "false" and meta["precision"] == "int8"
    export(net, hp, tmp_path / "m32.onnx")
    fp32, int8 = (probabilities(f, held.x) for f in (tmp_path / "m32.onnx", out))
    changed = np.flatnonzero(fp32.argmax(1) != int8.argmax(1))
    assert 0 < len(changed) < len(held.x)
    for i in changed[:5]:  # the message shows five
        want = (f"{held.names[i]}: fp32 {CATEGORIES[fp32[i].argmax()]} {fp32[i].max():.2f} -> "
                f"int8 {CATEGORIES[int8[i].argmax()]} {int8[i].max():.2f} (true {CATEGORIES[held.y[i]]})")
        assert want in said
    assert f"and {len(changed) - 5} more" in said if len(changed) > 5 else True
    for i in np.flatnonzero(fp32.argmax(1) == int8.argmax(1)):
        assert f"{held.names[i]}: " not in said


def test_an_int8_export_that_disagrees_is_refused_and_nothing_is_written(cache_dir, tmp_path,
                                                                         monkeypatch):
    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.deploy import quantize
    from mpo_lightning.export import main

    monkeypatch.setattr(quantize, "AGREEMENT", 1.01)  # more than any model can agree
    with pytest.raises(ExportError, match=r"m8.onnx: int8 picks fp32's category on only .* of 24 held-out"):
        main([f"ckpt={FIXTURE}", f"out={tmp_path / 'm8.onnx'}", "quantize=int8",
              f"calib={cache_dir / 'synthetic-tiny-seed0'}", "calib_n=16", "check_world=false"])
    assert list(tmp_path.iterdir()) == []  # no model, no temporary file
    # the default calibration is the checkpoint's own training cache: not on this machine
    with pytest.raises(ConfigError, match="calib=: the checkpoint's training cache .* is not on this"):
        main([f"ckpt={FIXTURE}", f"out={tmp_path / 'm8.onnx'}", "quantize=int8"])
    with pytest.raises(ConfigError, match="quantize=int4: none or int8"):
        main([f"ckpt={FIXTURE}", f"out={tmp_path / 'm8.onnx'}", "quantize=int4"])
    for option in ("fp32_layers=conv1", f"probe={tmp_path / 'labels.csv'}"):
        key = option.split("=")[0]
        with pytest.raises(ConfigError, match=f"{key}=: for an int8 model; give quantize=int8"):
            main([f"ckpt={FIXTURE}", f"out={tmp_path / 'm.onnx'}", option])


@pytest.mark.e2e  # simulates the held-out world and exports: end to end
def test_the_int8_check_joins_the_heldout_world_to_the_fold(cache_dir, tmp_path):
    """The agreement check's scans: the fold's test scans and every scan of the held-out world
    (at the checkpoint's preset: tiny here), simulated beside the fold's cache; each part's
    agreement reported apart."""
    from mpo_lightning.deploy.quantize import agreement, calibration_scans
    from mpo_lightning.export import main
    from mpo_lightning.models.inference import load_model

    hp = load_model(FIXTURE)[1]
    cache = str(cache_dir / "synthetic-tiny-seed0")
    _, fold, _ = calibration_scans(FIXTURE, hp, cache, 16, world=False)
    calib, held, what = calibration_scans(FIXTURE, hp, cache, 16)
    world = [n for n in held.names if n.startswith("heldout:")]
    assert len(calib) == 16 and len(fold.names) == 24 and held.names[:24] == fold.names
    assert len(world) == 6 * 10 * 4 == len(held.names) - 24 and len(held.y) == len(held.x) == 264
    assert what.endswith("and 240 scans of the held-out world")
    assert (cache_dir / "heldout-tiny-seed0" / "meta.json").is_file()
    fp32 = tmp_path / "m.onnx"
    assert main([f"ckpt={FIXTURE}", f"out={fp32}"]) == 0
    parts = agreement(fp32, fp32, held)["parts"]
    assert parts == {"fold": {"n": 24, "same_category": 1.0},
                     "held-out world": {"n": 240, "same_category": 1.0}}
