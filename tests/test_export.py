"""ONNX export: the zoo's models in ONNX Runtime give PyTorch's probabilities."""

import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from mpo_lightning import CATEGORIES
from mpo_lightning.export import ExportError, Probabilities, export
from mpo_lightning.models import create


def _model(name):
    torch.manual_seed(0)
    if name == "adaptive_fusion":
        from mpo_lightning.models import AdaptiveFusion

        return AdaptiveFusion(create("vgg", width=0.125), create("vgg_hcc_rwmp", width=0.125)), "both"
    modality = "both" if name == "late_fusion" else "depth"
    return create(name, width=0.125, in_channels=2 if modality == "both" else 1), modality


@pytest.mark.parametrize("name", ["vgg", "vgg_hcc_rwmp", "late_fusion", "adaptive_fusion"])
def test_export_matches_pytorch_in_onnxruntime(name, tmp_path):
    from tests.conftest import real_file

    net, modality = _model(name)
    hp = {"model_name": name, "class_names": list(CATEGORIES), "modality": modality}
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
        want = Probabilities(net.eval(), name == "adaptive_fusion")(x).numpy()
    np.testing.assert_allclose(got, want, atol=1e-4)
    np.testing.assert_allclose(got.sum(1), 1, atol=1e-5)


def test_a_mismatching_export_is_refused_and_not_written(tmp_path, monkeypatch):
    from mpo_lightning import export as export_module

    monkeypatch.setattr(export_module, "TOLERANCE", -1.0)  # no model can meet it
    net, modality = _model("vgg")
    with pytest.raises(ExportError, match=r"m.onnx: ONNX Runtime's probabilities differ"):
        export(net, {"model_name": "vgg", "class_names": list(CATEGORIES), "modality": modality},
               tmp_path / "m.onnx")
    assert not list(tmp_path.iterdir())
