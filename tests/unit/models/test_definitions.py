"""The paper's definitions, each on a small input whose answer is written here by hand or
computed here independently (NumPy, SciPy, plain autograd): what a layer, a fusion, a metric
or a figure *is*, not only that it runs, keeps its shape or sums to one. A change that keeps
shapes and sums but trains or tables another method under the paper's name fails here."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from mpo_lightning import CATEGORIES
from mpo_lightning.models import AdaptiveFusion, SoftmaxAverage, create
from mpo_lightning.models.zoo.layers import HCConv2d, RowWiseMaxPool

# ------------------------------------------------------------------ row-wise max pooling


def test_rwmp_is_the_maximum_of_each_row():
    x = torch.tensor([[[[0.0, 0.0, 7.0, 0.0, 0.0],        # one large value: that value
                        [-1.0, -2.0, -3.0, -4.0, -5.0],   # all negative: the largest, not the mean
                        [2.0, 2.0, 2.0, 2.0, 9.5]]]])     # at the seam
    out = RowWiseMaxPool()(x)
    assert out.shape == (1, 1, 3, 1)
    assert out.flatten().tolist() == [7.0, -1.0, 9.5]


def test_vgg_rwmp_classifies_the_row_maxima_of_pool5():
    torch.manual_seed(0)
    net = create("vgg_rwmp", width=0.125).eval()
    c = net.out_channels
    f = torch.zeros(2, c, 1, 12)
    f[0, :, 0, 5] = 3.0  # one column lit: its row maximum is 3 whatever the other columns
    f[1] = torch.rand(c, 1, 12)
    with torch.no_grad():
        expected = net.fc2(net.fc1(f.amax(-1).flatten(1)))
        torch.testing.assert_close(net.classify(f), expected)
        # the maxima alone decide: moving the lit column or adding smaller values changes nothing
        g = f.clone()
        g[0, :, 0, 5], g[0, :, 0, 9] = 0.0, 3.0
        g[0, :, 0, 0] = 1.0
        torch.testing.assert_close(net.classify(g)[0], net.classify(f)[0])
    assert net.fc1[0].in_features == c  # fc1 sees one value per channel and row (pool5: 1 row)


# ------------------------------------------------------------------ horizontal circular convolution


def test_hcc_first_column_sees_the_last():
    conv = HCConv2d(1, 1, 3, bias=False)
    with torch.no_grad():
        conv.weight.fill_(1.0)
    x = torch.zeros(1, 1, 4, 6)
    x[0, 0, 1, 5] = 1.0  # a delta in the last column, second row
    expected = torch.tensor([[1, 0, 0, 0, 1, 1],
                             [1, 0, 0, 0, 1, 1],
                             [1, 0, 0, 0, 1, 1],
                             [0, 0, 0, 0, 0, 0]], dtype=torch.float32)  # rows: zero padding
    torch.testing.assert_close(conv(x)[0, 0], expected)
    plain = nn.Conv2d(1, 1, 3, padding=1, bias=False)
    with torch.no_grad():
        plain.weight.fill_(1.0)
    assert plain(x)[0, 0, :3, 0].tolist() == [0.0, 0.0, 0.0]  # zero padding: no wrap


def _explicit_padding(x: np.ndarray, wrap: bool) -> np.ndarray:
    """One column each side: wrapped (the azimuth is a circle) or zeros; one zero row each side."""
    x = np.pad(x, ((0, 0), (0, 0), (0, 0), (1, 1)), mode="wrap" if wrap else "constant")
    return np.pad(x, ((0, 0), (0, 0), (1, 1), (0, 0)))


@pytest.mark.parametrize("name, wrap", [("vgg_hcc", True), ("vgg_hcc_rwmp", True), ("vgg", False)])
def test_every_convolution_equals_its_explicitly_padded_form(name, wrap):
    torch.manual_seed(0)
    net = create(name, width=0.0625).eval()
    convs = [m for m in net.features.modules() if isinstance(m, nn.Conv2d)]
    seen = {}
    hooks = [m.register_forward_hook(lambda m, i, o: seen.__setitem__(m, (i[0], o))) for m in convs]
    with torch.no_grad():
        net(torch.rand(2, 1, 32, 384))
    for h in hooks:
        h.remove()
    assert len(seen) == 8  # VGG-11's eight convolutions, each checked
    for m in convs:
        inp, out = seen[m]
        padded = torch.from_numpy(_explicit_padding(inp.numpy(), wrap))
        torch.testing.assert_close(out, F.conv2d(padded, m.weight), rtol=1e-4, atol=1e-5)


# ------------------------------------------------------------------ the fusions, on hand-built members


class Member(nn.Module):
    """A stand-in uni-modal member whose probabilities are set by hand: constant ``probs``, or
    (``probs=None``) a vote for the lit block of six 64-column blocks. pool5-like features:
    the mean of each 32 x 32 cell (1 x 12)."""

    def __init__(self, probs=None):
        super().__init__()
        self.probs = None if probs is None else torch.tensor(probs)
        self.scale = nn.Parameter(torch.tensor(8.0))

    def forward_features(self, x):
        return F.avg_pool2d(x, 32)

    def classify(self, features):
        if self.probs is not None:
            return self.probs.log().expand(len(features), -1) + 0 * self.scale
        return self.scale * features.reshape(len(features), 6, -1).mean(-1)  # 64-column blocks

    def forward(self, x):
        return self.classify(self.forward_features(x))


PD = [0.5, 0.3, 0.1, 0.05, 0.03, 0.02]
PR = [0.1, 0.1, 0.6, 0.1, 0.05, 0.05]


def test_softmax_average_is_the_mean_of_the_members_probabilities():
    fused = SoftmaxAverage(Member(PD), Member(PR)).eval()
    with torch.no_grad():
        p = fused(torch.rand(3, 2, 32, 384)).exp()
    torch.testing.assert_close(p, torch.tensor([[0.3, 0.2, 0.35, 0.075, 0.04, 0.035]] * 3))


def test_adaptive_fusion_weights_the_members_probabilities_by_the_gate():
    fused = AdaptiveFusion(Member(PD), Member(PR)).eval()
    with torch.no_grad():  # a gate that answers (0.75, 0.25) for every input
        fused.gate[-1].weight.zero_()
        fused.gate[-1].bias.copy_(torch.tensor([np.log(3.0), 0.0]))
        p = fused(torch.rand(2, 2, 32, 384)).exp()
    torch.testing.assert_close(p, torch.tensor([[0.4, 0.25, 0.225, 0.0625, 0.035, 0.0275]] * 2))
    torch.testing.assert_close(fused.last_weights, torch.tensor([[0.75, 0.25]] * 2))


def test_the_gate_is_a_function_of_its_input():
    torch.manual_seed(0)
    fused = AdaptiveFusion(Member(), Member()).eval()
    x = torch.rand(2, 2, 32, 384)
    x[1] *= 3  # other inputs, other features
    with torch.no_grad():
        w = fused.weights(x)
        assert (w[0] - w[1]).abs().max() > 1e-3, w
        for channel in (0, 1):  # it reads both members' features
            y = x.clone()
            y[:, channel] = torch.rand(2, 32, 384) * 3
            assert (fused.weights(y) - w).abs().max() > 1e-3, channel


def _one_informative_modality(n: int, generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Depth lights the block of its label; reflectance lights a random block: noise."""
    y = torch.randint(0, 6, (n,), generator=generator)
    noise = torch.randint(0, 6, (n,), generator=generator)
    x = torch.zeros(n, 2, 32, 384)
    cols = torch.arange(384) // 64
    x[:, 0] = (cols[None] == y[:, None]).float()[:, None, :]
    x[:, 1] = (cols[None] == noise[:, None]).float()[:, None, :]
    return x, y


def test_the_gate_learns_to_weight_the_informative_modality():
    g = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    fused = AdaptiveFusion(Member(), Member()).train()
    x, y = _one_informative_modality(64, g)
    with torch.no_grad():
        before = fused.eval().weights(x)[:, 0].mean()
    fused.train()
    opt = torch.optim.SGD([p for p in fused.parameters() if p.requires_grad], lr=0.5)
    for _ in range(20):  # the module's loss: cross-entropy on log P
        loss = F.cross_entropy(fused(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        after = fused.eval().weights(x)[:, 0].mean()
    assert 0.3 < before < 0.7 and after > 0.9, (float(before), float(after))
    assert float(fused.depth_model.scale) == 8.0  # the members stay as they were


# ------------------------------------------------------------------ early and late fusion


def test_early_fusion_is_one_network_on_the_two_channel_stack():
    torch.manual_seed(0)
    net = create("early_fusion", in_channels=2, width=0.0625).eval()
    conv1 = net.features.conv1[0]
    assert conv1.weight.shape[1] == 2  # depth and reflectance enter together, at conv1
    seen = []
    h = conv1.register_forward_hook(lambda m, i, o: seen.append(i[0]))
    x = torch.rand(2, 2, 32, 384)
    with torch.no_grad():
        out = net(x)
        h.remove()
        torch.testing.assert_close(seen[0], x)  # the stack itself, channel 0 depth, 1 reflectance
        y = x.clone()
        y[:, 1] = torch.rand(2, 32, 384)
        assert not torch.allclose(net(y), out)
        conv1.weight[:, 1] = 0  # without reflectance's filters at conv1, reflectance is not seen
        torch.testing.assert_close(net(y), net(x))


def test_late_fusion_joins_one_stream_per_modality_at_fc1():
    torch.manual_seed(0)
    net = create("late_fusion", in_channels=2, width=0.0625).eval()
    x = torch.rand(2, 2, 32, 384)
    with torch.no_grad():
        fd = net.depth(x[:, 0:1]).flatten(1)
        fr = net.reflectance(x[:, 1:2]).flatten(1)
        expected = net.fc2(net.fc1(torch.cat([fd, fr], 1)))
        torch.testing.assert_close(net(x), expected)
        # each stream sees its own modality only: silence the depth stream's first filters
        # and depth no longer matters, while reflectance still does
        net.depth.conv1[0].weight.zero_()
        y = x.clone()
        y[:, 0] = torch.rand(2, 32, 384)
        torch.testing.assert_close(net(y), net(x))
        y[:, 1] = torch.rand(2, 32, 384)
        assert not torch.allclose(net(y), net(x))


# ------------------------------------------------------------------ per-category accuracy and the tables


class Lookup(nn.Module):
    """Predicts the class written in the input's first pixel."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(()))

    def forward(self, x):
        return F.one_hot(x[:, 0, 0, 0].long(), 6).float() * 10 + self.w


def test_per_category_accuracy_is_recall_rows_are_true_classes(tmp_path):
    import lightning as L
    from torch.utils.data import DataLoader, TensorDataset

    from mpo_lightning.callbacks import ConfusionMatrix
    from mpo_lightning.models.module import PlaceClassifier

    # true: coast x3, forest x1, urban x2; predicted: coast, forest, forest, forest, urban, coast
    y = torch.tensor([0, 0, 0, 1, 5, 5])
    pred = torch.tensor([0, 1, 1, 1, 5, 0])
    x = torch.zeros(6, 1, 32, 384)
    x[:, 0, 0, 0] = pred.float()
    cb = ConfusionMatrix()
    trainer = L.Trainer(logger=False, callbacks=[cb], enable_progress_bar=False,
                        enable_model_summary=False, default_root_dir=tmp_path)
    module = PlaceClassifier(Lookup(), model_name="vgg", modality="depth")
    trainer.test(module, DataLoader(TensorDataset(x, y), batch_size=4), verbose=False)
    r = cb.report()
    # recall: coast 1 of 3, forest 1 of 1, urban 1 of 2 (precision would be 1/2, 1/3, 1/1)
    assert r["per_category"]["coast"] == pytest.approx(100 / 3)
    assert r["per_category"]["forest"] == pytest.approx(100.0)
    assert r["per_category"]["urban"] == pytest.approx(50.0)
    assert r["confusion"][0] == [1, 2, 0, 0, 0, 0]  # row: true coast; columns: predicted
    assert r["confusion"][5] == [1, 0, 0, 0, 0, 1]
    assert float(trainer.callback_metrics["test/acc"]) == pytest.approx(0.5)


def test_a_table_cell_is_the_mean_and_population_std_over_folds(tmp_path):
    from mpo_lightning.paper.tables import build, to_markdown

    totals, coast = [90.0, 95.0, 100.0], [80.0, 100.0, 100.0]
    for fold, (t, c) in enumerate(zip(totals, coast)):
        run = tmp_path / "vgg" / "depth" / f"fold={fold}"
        run.mkdir(parents=True)
        per = {k: 100.0 for k in CATEGORIES} | {"coast": c}
        (run / "metrics.json").write_text(json.dumps(
            {"model": "vgg", "modality": "depth", "fold": fold, "total": t, "per_category": per}))
    row = next(r for r in build(tmp_path, "table3", n_folds=3) if r["approach"] == "vgg")
    # mean 95; population std sqrt((25 + 0 + 25) / 3) = 4.0825 (the sample std would be 5.0)
    assert row["total"] == pytest.approx((95.0, 4.0825), abs=1e-4)
    assert row["coast"] == pytest.approx((93.3333, 9.4281), abs=1e-4)  # sqrt(800 / 9)
    md = to_markdown([row], "t", 3)
    assert "95.00 ± 4.08" in md and "population std" in md


# ------------------------------------------------------------------ rotation curves


class BrightColumn(nn.Module):
    """Predicts the 64-column block that holds the input's brightest column."""

    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.zeros(()))

    def forward(self, x):
        col = x[:, 0].amax(1).argmax(-1)
        return F.one_hot(col // 64, 6).float() + self.w


def test_rotation_curve_is_accuracy_after_a_circular_shift():
    from mpo_lightning.paper.figures import rotation_accuracy

    x = torch.zeros(6, 1, 32, 384)
    y = torch.arange(6)
    x[y, 0, :, 64 * y + 32] = 1.0  # the bright column in the middle of its class's block
    angle, acc = rotation_accuracy(BrightColumn(), x, y, batch=4)
    # 3.75 deg = 4 columns: the column stays in its block for 7 steps either way
    expected = np.zeros(96)
    expected[:8] = expected[88:] = 100.0
    np.testing.assert_array_equal(acc[:96], expected)
    assert acc[96] == 100.0 and angle[96] == 360.0
    # the same curve from NumPy's roll, column by column
    xs = x[:, 0].numpy()
    by_numpy = [100 * np.mean(np.roll(xs, 4 * a, -1).max(1).argmax(-1) // 64 == y.numpy())
                for a in range(96)]
    np.testing.assert_array_equal(acc[:96], by_numpy)


# ------------------------------------------------------------------ Grad-CAM


def _gradcam_by_autograd(net, x, target):
    """Selvaraju et al.: alpha_k = mean over positions of d y_c / d A_k at pool5;
    map = ReLU(sum_k alpha_k A_k), at pool5's resolution."""
    acts = []
    h = net.features.pool5.register_forward_hook(lambda m, i, o: acts.append(o))
    out = net(x)
    h.remove()
    a = acts[0]
    score = out.gather(1, target[:, None]).sum()
    grad = torch.autograd.grad(score, a)[0]
    alpha = grad.mean((2, 3), keepdim=True)
    return (alpha * a).sum(1).detach()


def test_gradcam_is_the_gradient_weighted_sum_of_pool5():
    from mpo_lightning.viz.gradcam import gradcam_pair

    torch.manual_seed(0)
    net = create("vgg", width=0.125).eval()
    x = torch.rand(3, 1, 32, 384)
    target = torch.tensor([0, 2, 5])
    signed = _gradcam_by_autograd(net, x, target)  # (3, 1, 12)
    ours = gradcam_pair(net, x, target, size=None)[""]
    torch.testing.assert_close(ours[1], signed, rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(ours[0], signed.clamp_min(0), rtol=1e-4, atol=1e-6)
    assert (signed < 0).any() and (signed > 0).any()  # so that the ReLU was tested


def test_class_average_is_over_the_correctly_classified_images_of_the_true_class():
    from mpo_lightning.viz.gradcam import class_maps, gradcam_pair

    torch.manual_seed(0)
    net = create("vgg", width=0.125).eval()
    x = torch.rand(8, 1, 32, 384)
    with torch.no_grad():
        pred = net(x).argmax(1)
    y = pred.clone()
    y[[1, 4]] = (pred[[1, 4]] + 1) % 6  # two wrong ones, left out of the averages
    maps = class_maps(net, [(x[:5], y[:5]), (x[5:], y[5:])], 6, size=None)
    relu = gradcam_pair(net, x, y, size=None)[""][0]
    ok = pred == y
    for c in range(6):
        keep = ok & (y == c)
        assert maps["counts"][c] == int(keep.sum())
        torch.testing.assert_close(maps["relu"][""][c], relu[keep].sum(0), rtol=1e-4, atol=1e-6)


# ------------------------------------------------------------------ the baselines' features


def test_spin_image_bins_a_point_by_radius_and_height():
    from mpo_lightning.paper.baselines import spin_image_features

    depth = np.zeros((1, 32, 384), np.float32)
    # row 8 looks at elevation 10.67 - 8 * 41.34 / 31 = 0.002 deg: 20 m away is rho 20 m, z 0 m
    depth[0, 8, 100] = 0.2
    # row 0 (+10.67 deg), 40 m: rho 39.31 m, z 7.41 m
    depth[0, 0, 7] = 0.4
    spin = spin_image_features(depth).reshape(16, 16)  # (radius bin, height bin)
    # radius bins of 50 / 16 = 3.125 m, height bins of 15 / 16 = 0.9375 m from -3 m:
    # (20 / 3.125, 3 / 0.9375) -> (6, 3); (39.31 / 3.125, 10.41 / 0.9375) -> (12, 11)
    expected = np.zeros((16, 16), np.float32)
    expected[6, 3] = expected[12, 11] = 0.5
    np.testing.assert_allclose(spin, expected)


def test_lbp_histograms_uniform_codes_per_azimuth_sector():
    from mpo_lightning.paper.baselines import lbp_features

    n = 32 * 96  # pixels per sector: 1 x 4 sectors along the azimuth
    flat = np.full((1, 32, 384), 0.5, np.float32)
    h = lbp_features(flat).reshape(4, 10) * n  # counts of the P + 2 = 10 uniform codes
    # a flat image: every neighbour >= the centre, all eight bits set, code 8; on the border
    # three neighbours lie outside (0): five bits set, code 5; at a corner five: code 3
    inner = np.zeros(10)
    inner[[5, 8]] = 2 * 96, n - 2 * 96
    outer = np.zeros(10)
    outer[[3, 5, 8]] = 2, 2 * 95 + 30, n - 2 - 220
    np.testing.assert_allclose(h, np.stack([outer, inner, inner, outer]), atol=1e-3)
    spot = flat.copy()
    spot[0, 16, 200] = 1.0  # in the third sector (columns 192-287): a local maximum, code 0
    h2 = lbp_features(spot).reshape(4, 10) * n
    np.testing.assert_allclose(h2[[0, 1, 3]], h[[0, 1, 3]], atol=1e-3)
    # its neighbours see one brighter neighbour: all bits still set, code 8
    np.testing.assert_allclose(h2[2], inner + np.eye(10)[0] - np.eye(10)[8], atol=1e-3)
