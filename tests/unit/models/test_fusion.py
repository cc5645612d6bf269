import json

import pytest
import torch

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.models import AdaptiveFusion, SoftmaxAverage, create
from mpo_lightning.train import train
from tests.helpers import NO_TEST_FIGURES, run_train, tiny_config


def members():
    torch.manual_seed(0)
    return create("vgg", width=0.125).eval(), create("vgg_hcc_rwmp", width=0.125).eval()


def test_softmax_average_is_mean_of_member_probabilities():
    d, r = members()
    fused = SoftmaxAverage(d, r).eval()
    x = torch.rand(4, 2, 32, 384)
    with torch.no_grad():
        expected = (d(x[:, :1]).softmax(-1) + r(x[:, 1:]).softmax(-1)) / 2
        torch.testing.assert_close(fused(x).exp(), expected, rtol=1e-5, atol=1e-6)


def test_gate_weights_are_a_distribution_and_only_the_gate_trains():
    d, r = members()
    fused = AdaptiveFusion(d, r).train()
    assert not d.training and not r.training  # members stay in eval mode
    x = torch.rand(5, 2, 32, 384)
    w = fused.weights(x)
    assert w.shape == (5, 2) and (w >= 0).all()
    torch.testing.assert_close(w.sum(-1), torch.ones(5))
    trainable = {n for n, p in fused.named_parameters() if p.requires_grad}
    assert trainable and all(n.startswith("gate.") for n in trainable)
    logp = fused(x)
    torch.testing.assert_close(logp.exp().sum(-1), torch.ones(5), rtol=1e-4, atol=1e-4)


def test_the_gate_takes_its_stored_float16_features_under_bf16_autocast():
    # the gate's training batches hold float16 pool5 (gate_data); autocast's cat refused them
    d, r = members()
    fused = AdaptiveFusion(d, r).train()
    with torch.no_grad():
        fd, fr = fused.member_features(torch.rand(3, 2, 32, 384))
        pd, pr = fused.probs(fd, fr)
    with torch.autocast("cpu", torch.bfloat16):
        w = fused._gate(fd.half(), fr.half(), pd, pr)
    assert w.dtype == torch.float32
    torch.testing.assert_close(w.sum(-1), torch.ones(3))


class _TwoPassGate(AdaptiveFusion):
    """The gate as it was: its own trunk passes under no_grad, then each member whole."""

    def forward(self, x):
        w = self.weights(x)
        pd = self.depth_model(x[:, :1]).softmax(-1)
        pr = self.reflectance_model(x[:, 1:]).softmax(-1)
        return torch.log(w[:, :1] * pd + w[:, 1:] * pr + 1e-12)


@pytest.mark.parametrize("reflectance_member", ["vgg_hcc_rwmp", "resnet20"])
def test_gate_runs_each_member_trunk_once_and_gives_what_two_passes_gave(reflectance_member):
    """The gate and the members' heads share one pass of each trunk: the probabilities, the
    gate's gradient and Grad-CAM's maps are what the two passes gave."""
    from mpo_lightning.viz.gradcam import gradcam_pair

    torch.manual_seed(0)
    d, r = create("vgg", width=0.125).eval(), create(reflectance_member, width=0.125).eval()
    fused = AdaptiveFusion(d, r)
    before = _TwoPassGate(d, r)
    before.gate = fused.gate  # the same gate and members: only the forward differs
    x, y = torch.rand(6, 2, 32, 384), torch.randint(0, 6, (6,))

    passes = []
    for trunk in (d.features, r.features if hasattr(r, "features") else r.layers):
        trunk.register_forward_hook(lambda *_: passes.append(1))
    out = fused.eval()(x)
    assert len(passes) == 2  # one trunk pass per member
    torch.testing.assert_close(out, before.eval()(x), rtol=0, atol=1e-6)

    grads = []
    for net in (fused.train(), before.train()):
        torch.manual_seed(1)  # the gate's dropout alike
        net.zero_grad()
        torch.nn.functional.cross_entropy(net(x), y).backward()
        grads.append([p.grad.clone() for p in net.gate.parameters()])
    for a, b in zip(*grads):
        torch.testing.assert_close(a, b)

    cams = [gradcam_pair(net.eval(), x, y, "pool5", None) for net in (fused, before)]
    for stream in ("depth", "reflectance"):
        assert cams[0][stream][0].abs().sum() > 0
        for a, b in zip(cams[0][stream], cams[1][stream]):  # ReLU'd and signed
            torch.testing.assert_close(a, b)


@pytest.mark.parametrize("fusion", [SoftmaxAverage, AdaptiveFusion])
def test_a_member_without_a_head_on_its_features_is_refused(fusion):
    class Trunk(torch.nn.Module):  # forward_features, but no classify to reuse them with
        def forward_features(self, x):
            return x[..., :12]

    with pytest.raises(ConfigError, match=rf"model.members.reflectance: {fusion.__name__} needs .*Trunk"):
        fusion(members()[0], Trunk())


def test_late_fusion_sees_both_modalities():
    torch.manual_seed(0)
    net = create("late_fusion", in_channels=2, width=0.125).eval()
    x = torch.rand(2, 2, 32, 384)
    y = x.clone()
    y[:, 1] = torch.rand(2, 32, 384)
    with torch.no_grad():
        assert not torch.allclose(net(x), net(y))
        z = x.clone()
        z[:, 0] = torch.rand(2, 32, 384)
        assert not torch.allclose(net(x), net(z))


def test_fusion_needs_both_modalities():
    with pytest.raises(ConfigError, match="data.modality=both"):
        create("early_fusion", in_channels=1)


@pytest.mark.e2e
def test_every_trainable_config_trains_and_tests(cache_dir, tmp_path):
    # without the test-time figures (~40 % of a tiny run): each model's Grad-CAM layers are
    # tested in test_gradcam, the figures of a run end to end in test_figures and below
    names = "vgg,vgg_hcc,vgg_rwmp,vgg_hcc_rwmp,resnet20,early_fusion,late_fusion"
    r = run_train(f"model={names}", *NO_TEST_FIGURES, cache_dir=cache_dir, output_root=tmp_path,
                  multirun=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    found = {json.loads(p.read_text())["model"]: json.loads(p.read_text())["modality"]
             for p in tmp_path.rglob("metrics.json")}
    assert found == {"vgg": "depth", "vgg_hcc": "depth", "vgg_rwmp": "depth",
                     "vgg_hcc_rwmp": "depth", "resnet20": "depth", "early_fusion": "both",
                     "late_fusion": "both"}


@pytest.mark.e2e
@pytest.mark.xdist_group("table3")
def test_member_fusions_from_checkpoints(cache_dir, tmp_path, table3_tiny):
    # a fusion run before its members exist: one line naming the file and the command
    r = run_train("model=softmax_average", cache_dir=cache_dir, output_root=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    out = r.stdout + r.stderr
    assert "vgg/depth/fold=0/checkpoints/best.ckpt does not exist" in out
    assert "python -m mpo_lightning.train model=vgg data.modality=depth fold=0" in out

    # the members and fusions of reproduce's table3 on the tiny fold 0 (its own sweeps)
    assert table3_tiny["rc"] == 0, table3_tiny["out"][-3000:]
    table3 = table3_tiny["root"] / "table3_quick"
    avg = json.loads((table3 / "softmax_average" / "both" / "fold=0" / "metrics.json").read_text())
    assert avg["epochs"] == 0 and avg["n_test"] == 24
    depth0 = table3 / "vgg" / "depth" / "fold=0" / "checkpoints" / "best.ckpt"
    refl0 = table3 / "vgg_hcc_rwmp" / "reflectance" / "fold=0" / "checkpoints" / "best.ckpt"
    members = [f"model.members.depth.ckpt='{depth0}'", f"model.members.reflectance.ckpt='{refl0}'"]
    # the same members named by path, in this process, with Grad-CAM and the rotation sweep
    # through the gate (the sweeps above leave both out), leaned by the members' typicality
    # (the default gate: prior and lean)
    train(tiny_config("model=adaptive_fusion", *members,
                      cache_dir=cache_dir, output_root=tmp_path))
    run = tmp_path / "default" / "adaptive_fusion" / "both" / "fold=0"
    ada = json.loads((run / "metrics.json").read_text())
    assert (ada["config"]["model"]["gate_prior"], ada["config"]["model"]["gate_typicality"],
            ada["config"]["model"]["gate_shrink"]) == (0.05, 1.0, 0.25)
    # its gate trained on the scans and two corrupted views of each, where one member fails more
    info = ada["gate"]
    assert info["views"] == 3 and set(info["corrupt"]) == {"depth_scale", "ray_drop", "intensity_gain",
                                                           "range_cut"}
    assert info["train"]["n"] == 3 * info["scans"] and info["corrupted_views"]["n"] == 2 * info["scans"]
    # table3's row of the paper's gate beside it: its own folder, neither prior nor lean
    paper_run = table3 / "paper_gate" / "adaptive_fusion" / "both" / "fold=0"
    paper = json.loads((paper_run / "metrics.json").read_text())
    assert (paper["config"]["model"]["gate_prior"], paper["config"]["model"]["gate_typicality"]) == (0, 0)
    assert paper["config"]["variant"] == "paper_gate" and "typicality" not in paper["gate"]["test"]
    assert (paper["config"]["model"]["gate_views"], paper["config"]["model"]["gate_corrupt"]) == (1, None)
    assert paper["config"]["model"]["gate_shrink"] == 1.0
    from mpo_lightning.models.checkpoints import read_checkpoint

    state = read_checkpoint(run / "checkpoints" / "best.ckpt")["state_dict"]
    for m in (0, 1):  # each member's statistics fitted on the gate's scans, in the checkpoint
        assert state[f"net.typicality.{m}.precision"].abs().sum() > 0
        assert state[f"net.typicality.{m}.scale"][1] != 1
    assert set(ada["gate"]["test"]["typicality"]) == {"depth", "reflectance"}
    assert ada["epochs"] >= 1 and set(ada["gate_weights"]) == set(avg["per_category"])
    assert len(ada["rotation"]["angle"]) == 13
    summary = json.loads((run / "figures" / "test_gradcam_average.json").read_text())
    assert all(set(entry["relu_max"]) == {"depth", "reflectance"} for entry in summary.values())
    for w in ada["gate_weights"].values():
        assert w["depth"] >= 0 and w["reflectance"] >= 0
        assert w["depth"] + w["reflectance"] == pytest.approx(1, abs=1e-4)
    # the refusals below are the entry point's, in this process: the one-line exit 2 of a
    # ConfigError is held by the first check above
    # a checkpoint of a different model where a member is expected: one clear line
    with pytest.raises(ConfigError, match="holds a vgg_hcc_rwmp model, but model.members.depth.model is vgg"):
        train(tiny_config("model=softmax_average", f"model.members.depth.ckpt='{refl0}'",
                          "experiment_name=x", cache_dir=cache_dir, output_root=tmp_path))
    # members of fold 0 in a fold-1 fusion: they were trained on fold 1's test set
    with pytest.raises(ConfigError, match="was trained with fold=0, this run has fold=1"):
        train(tiny_config("model=softmax_average", "fold=1", *members, cache_dir=cache_dir,
                          output_root=tmp_path))
    # ... or on other data (another simulator seed): refused before anything is simulated
    with pytest.raises(ConfigError, match="data_fingerprint="):
        train(tiny_config("model=softmax_average", "data.sim_seed=7", *members, cache_dir=cache_dir,
                          output_root=tmp_path))
    assert not list(cache_dir.glob("*seed7*"))


def test_a_member_without_recorded_fold_is_let_through_with_a_warning(caplog):
    from pathlib import Path

    from mpo_lightning.models import check_provenance

    with caplog.at_level("WARNING"):
        check_provenance(Path("old.ckpt"), {"model_name": "vgg"}, "depth", 3, "abc")
    assert "old.ckpt records no fold" in caplog.text
    check_provenance(Path("new.ckpt"), {"fold": 3, "data_fingerprint": "abc"}, "depth", 3, "abc")
    with pytest.raises(ConfigError, match="new.ckpt was trained with fold=2, this run has fold=3"):
        check_provenance(Path("new.ckpt"), {"fold": 2, "data_fingerprint": "abc"}, "depth", 3, "abc")
