"""Grad-CAM maps that mean something: they find a planted blob, follow a rotation, wrap."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from mpo_lightning.models import create
from mpo_lightning.viz.gradcam import gradcam, gradcam_layers, upsample_circular


def blob_data(n, generator):
    """Class 1 carries a bright 8 x 24 blob at a random column; class 0 is noise only."""
    x = torch.rand(n, 1, 32, 384, generator=generator) * 0.3
    y = torch.arange(n) % 2
    cols = torch.randint(0, 384 - 24, (n,), generator=generator)
    for i in torch.nonzero(y == 1).flatten().tolist():  # test data, not a hot path
        x[i, 0, 12:20, cols[i]:cols[i] + 24] = 1.0
    return x, y, cols


@pytest.fixture(scope="module")
def blob_model():
    """A tiny vgg_hcc_rwmp trained to tell noise (0) from noise with a blob (1)."""
    g = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    net = create("vgg_hcc_rwmp", width=0.125, num_classes=2)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    x, y, _ = blob_data(256, g)
    net.train()
    for _ in range(8):  # BN's running statistics need ~50 steps before eval mode agrees
        for i in range(0, 256, 32):
            loss = F.cross_entropy(net(x[i:i + 32]), y[i:i + 32])
            opt.zero_grad()
            loss.backward()
            opt.step()
    return net.eval(), g


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_peak_lies_inside_a_planted_blob(blob_model):
    net, g = blob_model
    xt, yt, cols = blob_data(40, g)
    with torch.no_grad():
        assert (net(xt).argmax(1) == yt).float().mean() > 0.9
    maps = gradcam(net, xt, torch.ones(40, dtype=torch.long))[""]
    hits = []
    for i in torch.nonzero(yt == 1).flatten().tolist():
        peak = int(maps[i].sum(0).argmax())
        hits.append(cols[i] - 16 <= peak <= cols[i] + 24 + 16)  # within pool5's 32-px cell
    assert np.mean(hits) >= 0.9


def test_map_of_shifted_input_shifted_back_matches(blob_model):
    net, g = blob_model
    x, y, _ = blob_data(6, g)
    x = x[y == 1]
    target = torch.ones(len(x), dtype=torch.long)
    base = gradcam(net, x, target)[""]
    for shift in (32, 160, 224):
        moved = gradcam(net, torch.roll(x, shift, -1), target)[""]
        back = torch.roll(moved, -shift, -1)
        for a, b in zip(base, back):
            assert a.max() > 0
            corr = np.corrcoef(a.flatten().numpy(), b.flatten().numpy())[0, 1]
            assert corr >= 0.9


def test_upsampling_wraps_across_the_seam():
    cam = torch.zeros(1, 1, 1, 12)
    cam[..., 0] = 1.0
    up = upsample_circular(cam, (32, 384))[0, 0, 0]
    assert up.shape == (384,) and float(up.max()) > 0.98  # peak between pixel centres 15, 16
    assert abs(float(up[0]) - float(up[-1])) < 0.05  # continuous across 0/360 deg
    plain = F.interpolate(cam, size=(32, 384), mode="bilinear")[0, 0, 0]
    assert float(plain[-1]) == 0.0 and float(plain[0]) == 1.0  # the seam the wrap repairs


def test_one_map_per_stream_for_fusions():
    torch.manual_seed(0)
    assert set(gradcam_layers(create("late_fusion", in_channels=2, width=0.125))) == {
        "depth", "reflectance"}
    assert set(gradcam_layers(create("early_fusion", in_channels=2, width=0.125))) == {""}
    net = create("late_fusion", in_channels=2, width=0.125).eval()
    maps = gradcam(net, torch.rand(2, 2, 32, 384), torch.tensor([0, 3]))
    assert {k: tuple(v.shape) for k, v in maps.items()} == {"depth": (2, 32, 384),
                                                            "reflectance": (2, 32, 384)}
    assert not net.training


def test_rotation_overlay_averages_folds(tmp_path):
    import json

    from mpo_lightning.plots import load_curves, main

    for fold, acc in ((0, [90, 50, 90]), (1, [70, 30, 70])):
        run = tmp_path / f"fold={fold}"
        run.mkdir()
        (run / "metrics.json").write_text(json.dumps({"model": "vgg", "modality": "depth", "fold": fold}))
        (run / "rotation.csv").write_text("angle_deg,accuracy\n" + "".join(
            f"{a},{v}\n" for a, v in zip((0, 180, 360), acc)))
    curves = load_curves([str(tmp_path)])
    (label, (angle, acc)), = curves.items()
    assert label == "vgg (depth) [2 runs]" and acc.tolist() == [80, 40, 80]
    assert main(["rotation", str(tmp_path), "--out", str(tmp_path / "r.png")]) == 0
    assert (tmp_path / "r.png").stat().st_size > 1000


def test_resnet20_maps_come_from_its_last_stage():
    net = create("resnet20", width=0.5).eval()
    (stream, layer), = gradcam_layers(net).items()
    assert stream == "" and layer is net.layers
    assert gradcam(net, torch.rand(2, 1, 32, 384), torch.tensor([1, 2]))[""].shape == (2, 32, 384)


class BiasChosen(torch.nn.Module):
    """Class 0 is what the biases choose: every feature argues against it (weights -1, bias
    +10), class 1 is the features' sum. On dim inputs class 0 wins with no positive evidence."""

    def __init__(self):
        super().__init__()
        self.conv = torch.nn.Conv2d(1, 4, 3, padding=1)
        torch.nn.init.constant_(self.conv.weight, 0.1)
        torch.nn.init.zeros_(self.conv.bias)
        self.pool5 = torch.nn.ReLU()
        self.fc = torch.nn.Linear(4, 2)
        with torch.no_grad():
            self.fc.weight.copy_(torch.tensor([[-1.0] * 4, [1.0] * 4]))
            self.fc.bias.copy_(torch.tensor([10.0, 0.0]))

    def gradcam_layers(self, layer="pool5"):
        return {"": self.pool5}

    def forward(self, x):
        return self.fc(self.pool5(self.conv(x)).mean((2, 3)))


def test_a_class_chosen_by_the_biases_has_a_zero_gradcam_and_is_explained():
    from mpo_lightning.callbacks.gradcam import _caption
    from mpo_lightning.viz.gradcam import gradcam_pair, zero_feature_logits
    from mpo_lightning.viz.gradcam import summary as _summary

    net = BiasChosen().eval()
    x = torch.rand(3, 1, 32, 384) * 0.5
    assert (net(x).argmax(1) == 0).all()  # correctly classified as class 0
    (relu, signed), = gradcam_pair(net, x, torch.zeros(3, dtype=torch.long)).values()
    assert relu.abs().max() == 0 and signed.max() < 0  # the paper's map vanishes, the signed one not
    assert torch.allclose(gradcam(net, x, torch.zeros(3, dtype=torch.long))[""], relu)
    zero = zero_feature_logits(net, x)
    assert torch.allclose(zero, torch.tensor([[10.0, 0.0]]).expand(3, 2))
    summary = _summary(["bias", "sum"], torch.tensor([3.0, 0.0]),
                       {"": relu.mean(0, keepdim=True).expand(2, -1, -1).numpy()},
                       {"": (signed / signed.abs().max()).mean(0, keepdim=True).expand(2, -1, -1).numpy()},
                       zero.mean(0, keepdim=True).expand(2, 2))
    assert summary["bias"]["zero_evidence_top"] and summary["bias"]["signed_positive_share"][""] == 0
    assert "the biases choose it" in _caption(summary["bias"], "")
    assert _caption(summary["sum"], "") == "no correct image"
    # class 1, where the features do argue for it, keeps a positive map
    (relu1, _), = gradcam_pair(net, x, torch.ones(3, dtype=torch.long)).values()
    assert relu1.min() > 0


def test_examples_are_spread_over_the_split_not_neighbouring_frames():
    from mpo_lightning.viz.gradcam import spread_examples

    labels = torch.tensor([0] * 10 + [1] * 5 + [2])
    assert spread_examples(labels, 4, 2) == [(0, 0), (0, 9), (1, 10), (1, 14), (2, 15)]
    assert spread_examples(labels, 4, 3)[:3] == [(0, 0), (0, 4), (0, 9)]  # 4.5 rounds to even


def test_explain_writes_its_figure_data_and_draws_the_same_figure_from_it_alone(tmp_path, real_panorama):
    import json

    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.data.inputs import read_input
    from mpo_lightning.explain import explain
    from mpo_lightning.models.inference import load_model
    from tests.conftest import REPO

    ckpt = REPO / "tests" / "fixtures" / "vgg_w0.0625_e9bf703.ckpt"
    out = tmp_path / "e.png"
    # a target the fixture's features argue for (the predicted one has a zero map)
    result = explain([f"ckpt={ckpt}", f"input={real_panorama}", f"out={out}", "target=parking_out"])
    data = json.loads(out.with_suffix(".json").read_text())
    assert data["predicted"] == result["predicted"] and data["target"] == "parking_out"
    assert sum(data["probabilities"]) == pytest.approx(1, abs=1e-5)
    cam = torch.tensor(data["maps"][""])
    assert cam.shape == (1, 12) and cam.max() > 0  # pool5's resolution: a few numbers, not pixels
    # upsampled, the kept map is the map at the input's size, as Grad-CAM draws it
    net, hp = load_model(ckpt)
    x = read_input(real_panorama, hp)[None]
    full = gradcam(net, x, torch.tensor([3]))[""][0]
    assert torch.allclose(upsample_circular(cam[None, None], (32, 384))[0, 0], full, atol=1e-6)
    # drawn again from the data, with the checkpoint gone: the same picture
    moved = tmp_path / "gone.ckpt"
    moved.write_bytes(ckpt.read_bytes())
    explain([f"ckpt={moved}", f"input={real_panorama}", f"out={tmp_path / 'm.png'}", "target=parking_out"])
    moved.unlink()
    again = tmp_path / "again.png"
    explain([f"data={tmp_path / 'm.json'}", f"out={again}"])
    assert again.read_bytes() == out.read_bytes() and not again.with_suffix(".json").exists()
    with pytest.raises(ConfigError, match="ckpt= with data=: the figure data says"):
        explain([f"data={tmp_path / 'm.json'}", f"ckpt={ckpt}", f"out={again}"])
    (tmp_path / "bad.json").write_text('{"version": 1, "input"')
    with pytest.raises(ConfigError, match=r"data=.*bad.json: not readable as explain's figure data"):
        explain([f"data={tmp_path / 'bad.json'}", f"out={again}"])
    with pytest.raises(ConfigError, match="sensor='hdl99': no such preset"):
        explain([f"ckpt={ckpt}", f"input={real_panorama}", f"out={again}", "sensor=hdl99"])
