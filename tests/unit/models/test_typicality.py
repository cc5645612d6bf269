"""A member's typicality (``model.gate_typicality``): Mahalanobis distances to the reference
scans' class means, standardised on them, and the gate leaned away from the atypical member at
test only."""

import pytest
import torch

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.models import AdaptiveFusion, create
from mpo_lightning.models.gate_data import GateInputs, member_outputs
from mpo_lightning.models.typicality import Typicality


def _clusters(n=300, dim=8, seed=0):
    g = torch.Generator().manual_seed(seed)
    y = torch.arange(n) % 3
    centres = torch.tensor([[4.0] + [0.0] * (dim - 1), [0.0, 4.0] + [0.0] * (dim - 2),
                            [0.0] * (dim - 1) + [4.0]])
    return centres[y] + torch.randn(n, dim, generator=g), y


def test_reference_scans_score_zero_mean_unit_std_and_far_ones_score_high():
    z, y = _clusters()
    t = Typicality(num_classes=4, dim=8)  # class 3 has no reference scan
    t.fit(z, y)
    s = t(z)
    assert s.mean().abs() < 1e-4 and (s.std() - 1).abs() < 1e-3
    near, _ = _clusters(60, seed=1)  # new draws of the same classes
    far = near + 12.0  # shifted off every class
    assert t(far).min() > t(near).max()
    assert t(near).mean().abs() < 0.5
    # the absent class's mean is never the nearest: a scan at the origin is scored against
    # the three real classes, as a scan there would be without the fourth
    three = Typicality(num_classes=3, dim=8)
    three.fit(z, y)
    torch.testing.assert_close(t(torch.zeros(1, 8)), three(torch.zeros(1, 8)))


def test_unfitted_typicality_scores_every_scan_the_same():
    t = Typicality(num_classes=6, dim=5)
    s = t(torch.randn(7, 5) * 10)
    assert torch.equal(s, s[:1].expand(7))


def _fusion(beta):
    torch.manual_seed(0)
    d, r = create("vgg", width=0.125).eval(), create("vgg_hcc_rwmp", width=0.125).eval()
    return AdaptiveFusion(d, r, gate_typicality=beta)


def test_the_gate_leans_away_from_the_member_that_finds_the_scan_atypical_at_test_only():
    torch.manual_seed(0)
    fused = _fusion(0.02)  # small: 64 references in 128 dimensions put new scans far off
    ref = torch.rand(64, 2, 32, 384)
    y = torch.arange(64) % 6
    out = member_outputs(fused, ref, 32)
    unfitted = fused.eval().weights(ref[:4])
    fused.fit_typicality(out, y)
    # a scan whose depth is unlike the references' and whose reflectance is one of them
    odd = ref[:4].clone()
    odd[:, 0] = torch.rand(4, 32, 384) * 2
    s = fused.typicality_scores(*fused.member_features(odd))
    assert (s[:, 0] > s[:, 1] + 1).all()
    w = fused.eval().weights(odd)
    plain = fused.gate_typicality
    fused.gate_typicality = 0.0
    w0 = fused.weights(odd)
    fused.gate_typicality = plain
    # the lean is exactly beta (s_d - s_r) on the log-odds of reflectance
    lean = torch.log(w[:, 1] / w[:, 0]) - torch.log(w0[:, 1] / w0[:, 0])
    torch.testing.assert_close(lean, 0.02 * (s[:, 0] - s[:, 1]), rtol=1e-3, atol=1e-3)
    assert (w[:, 1] > w0[:, 1]).all()
    # in training the gate sees no lean (its loss could only learn to undo it)
    fused.train()
    torch.manual_seed(1)  # the same dropout draw both times
    leaned = fused.weights(odd)
    fused.gate_typicality = 0.0
    torch.manual_seed(1)
    torch.testing.assert_close(leaned, fused.weights(odd))
    fused.gate_typicality = plain
    # before fitting the two members' scores cancel: the plain gate's weights
    fresh = _fusion(0.02).eval()
    torch.testing.assert_close(fresh.weights(ref[:4]), unfitted)


def test_the_lean_travels_in_the_state_dict():
    torch.manual_seed(0)
    fused = _fusion(1.0)
    ref = torch.rand(48, 2, 32, 384)
    fused.fit_typicality(member_outputs(fused, ref, 16), torch.arange(48) % 6)
    again = _fusion(1.0)
    again.load_state_dict(fused.state_dict())
    x = torch.rand(3, 2, 32, 384)
    torch.testing.assert_close(again.eval().weights(x), fused.eval().weights(x))
    assert any(k.startswith("typicality.") for k in fused.state_dict())
    assert not any(k.startswith("typicality.") for k in _fusion(0.0).state_dict())


def test_bad_typicality_settings_are_refused_by_key():
    with pytest.raises(ConfigError, match=r"model.gate_typicality=-1"):
        _fusion(-1.0)

    class Bare(torch.nn.Module):  # a trunk and a head, but no embedding to measure in
        def forward_features(self, x):
            return x.mean((2, 3), keepdim=True)

        def classify(self, f):
            return torch.flatten(f, 1).repeat(1, 6)

    d = create("vgg", width=0.125).eval()
    with pytest.raises(ConfigError, match="gate_typicality: the reflectance member .Bare. has no embed"):
        AdaptiveFusion(d, Bare(), gate_typicality=1.0)
    AdaptiveFusion(d, Bare())  # without the lean it needs none


def test_gate_inputs_of_the_first_view_fit_what_the_scans_fit():
    """fit_typicality on GateInputs is the members' embeddings of those scans."""
    torch.manual_seed(0)
    fused = _fusion(1.0)
    ref = torch.rand(30, 2, 32, 384)
    y = torch.arange(30) % 6
    out = member_outputs(fused, ref, 8)
    fused.fit_typicality(GateInputs(*out), y)
    with torch.no_grad():
        z = fused.depth_model.embed(fused.depth_model.forward_features(ref[:, :1]))
    direct = Typicality(6, z.shape[1])
    direct.fit(z, y)
    torch.testing.assert_close(fused.typicality[0].means, direct.means, rtol=1e-2, atol=1e-2)


def test_the_diagnosis_ranks_each_members_errors_by_its_typicality():
    from mpo_lightning.callbacks.gate import typicality_diagnosis

    y = torch.tensor([0, 1, 2, 3])
    right, wrong = torch.eye(6)[y], torch.eye(6)[(y + 1) % 6]
    pd = torch.stack([right[0], right[1], wrong[2], wrong[3]])  # depth wrong on the last two
    s = torch.tensor([[0.1, 5.0], [0.2, 0.0], [3.0, 0.0], [2.0, 1.0]])
    out = typicality_diagnosis(s, pd, right, y)
    assert out["depth"]["auroc_wrong"] == 1.0  # its wrong scans are its least typical
    assert out["reflectance"]["auroc_wrong"] is None  # never wrong: undefined
    assert out["depth"]["mean"] == pytest.approx(1.325)
