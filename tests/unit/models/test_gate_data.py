"""What the adaptive fusion's gate trains on (``model.gate_data``): the validation set holds no
training scan, a cross-fitted member never scores a scan it trained on, and a gate whose data
shows one member always wrong learns to trust the other."""

from types import SimpleNamespace

import lightning as L
import numpy as np
import pytest
import torch
from torch import nn

from mpo_lightning.callbacks.gate import gate_auroc
from mpo_lightning.core.errors import ConfigError
from mpo_lightning.models import AdaptiveFusion, create, register_model, unregister_model
from mpo_lightning.models.gate_data import (
    GateDataModule,
    GateInputs,
    cross_fit,
    gate_datamodule,
    member_outputs,
    set_groups,
)
from mpo_lightning.models.module import PlaceClassifier
from tests.helpers import tiny_config

QUIET = {"logger": False, "enable_checkpointing": False, "enable_model_summary": False,
         "enable_progress_bar": False, "num_sanity_val_steps": 0, "limit_val_batches": 0,
         "accelerator": "cpu", "devices": 1}


def _member_checkpoint(path, model: str, modality: str, val_split: str, epochs: int = 1,
                       lr: float = 1e-2, **model_kwargs) -> dict:
    """A checkpoint of an untrained member in the layout ``train`` writes (what the fusion
    and the cross-fit read of it)."""
    torch.manual_seed(0)
    net = create(model, in_channels=1, **model_kwargs)
    torch.save({"state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
                "hyper_parameters": {"model_name": model, "modality": modality, "in_channels": 1,
                                     "model_kwargs": model_kwargs, "lr": lr, "momentum": 0.9,
                                     "weight_decay": 0.0, "schedule": "constant", "fold": 0,
                                     "class_names": ["c"] * 6},
                "datamodule_hyper_parameters": {"val_split": val_split, "batch_size": 16},
                "epoch": epochs - 1}, path)
    return {"model": model, "ckpt": str(path), "fold": 0}


def _members(tmp_path, val_split: str) -> dict:
    return {"depth": _member_checkpoint(tmp_path / "d.ckpt", "vgg", "depth", val_split, width=0.125),
            "reflectance": _member_checkpoint(tmp_path / "r.ckpt", "vgg_hcc_rwmp", "reflectance",
                                              val_split, width=0.125)}


def _fusion(members: dict, **kw) -> AdaptiveFusion:
    from mpo_lightning.models import load_member

    return AdaptiveFusion(*(load_member(members[m], m) for m in ("depth", "reflectance")), **kw)


def _fold(cache_dir, tmp_path, *overrides):
    from hydra.utils import instantiate

    cfg = tiny_config("model=adaptive_fusion", *overrides, cache_dir=cache_dir, output_root=tmp_path)
    dm = instantiate(cfg.data)
    dm.prepare_data()
    dm.setup("fit")
    return dm


class _Seen(L.Callback):
    """Every batch the gate's loss was computed on, as the training step received it."""

    def __init__(self):
        self.depth: list[torch.Tensor] = []
        self.gate_training: set[bool] = set()

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        self.depth.append(batch[0].depth.float())
        self.gate_training.add(pl_module.net.gate.training)


def test_gate_data_val_never_puts_a_training_scan_into_the_gates_loss(cache_dir, tmp_path):
    members = _members(tmp_path, "set")
    dm = _fold(cache_dir, tmp_path)
    fusion = _fusion(members, gate_data="val").train()
    gate_dm = gate_datamodule(fusion, dm, members, tmp_path, {"accelerator": "cpu"})
    # left in training mode (Lightning's fit keeps a module's mode: the gate's dropout and
    # prior would be off), its members in eval mode
    assert fusion.training and fusion.gate.training and not fusion.depth_model.training
    seen = _Seen()
    trainer = L.Trainer(max_epochs=2, callbacks=[seen], **QUIET)
    module = PlaceClassifier(fusion, lr=1e-2, model_name="adaptive_fusion").eval()
    trainer.fit(module, datamodule=gate_dm)  # evaluated before: it trains in training mode
    assert seen.gate_training == {True}
    rows = torch.cat(seen.depth).flatten(1)
    batch = int(dm.hparams.eval_batch_size)
    per_split = {s: member_outputs(fusion, dm.tensors(s)[0], batch).depth.float().flatten(1)
                 for s in ("train", "val")}
    closest = {s: torch.cdist(rows, f, compute_mode="donot_use_mm_for_euclid_dist").min(1).values
               for s, f in per_split.items()}
    assert len(rows) == 2 * dm.counts["val"]  # every validation scan, each epoch
    assert (closest["val"] == 0).all()  # each row is a validation scan's own features
    assert (closest["train"] > 0).all()  # and none is a training scan's


def test_under_gate_data_val_typicality_is_measured_against_the_members_training_scans(
        cache_dir, tmp_path):
    # how unlike what a member trained on: the validation set is the gate's data, not that
    members = _members(tmp_path, "set")
    dm = _fold(cache_dir, tmp_path)
    fusion = _fusion(members, gate_data="val", gate_typicality=1.0)
    gate_dm = gate_datamodule(fusion, dm, members, tmp_path, {"accelerator": "cpu"})
    reference, y = gate_dm.reference
    x_train, y_train = dm.tensors("train")
    assert len(y) == dm.counts["train"] != len(gate_dm.y) == dm.counts["val"]
    assert torch.equal(y, y_train.cpu())
    want = member_outputs(fusion, x_train, int(dm.hparams.eval_batch_size)).depth
    torch.testing.assert_close(reference.depth, want, rtol=0, atol=0)
    assert gate_dm.info["typicality_reference"] == {"split": "train", "scans": len(y)}
    # train's gate scans are the members' training scans: their first view is the reference
    train_dm = gate_datamodule(_fusion(members, gate_typicality=1.0), dm, members, tmp_path, {})
    torch.testing.assert_close(train_dm.reference[0].depth, want, rtol=0, atol=0)


def test_gate_data_val_refuses_members_that_trained_on_the_validation_set(cache_dir, tmp_path):
    members = _members(tmp_path, "none")
    dm = _fold(cache_dir, tmp_path)
    with pytest.raises(ConfigError, match="depth member was trained with data.val_split=none"):
        gate_datamodule(_fusion(members, gate_data="val"), dm, members, tmp_path, {})
    dm = _fold(cache_dir, tmp_path, "data.val_split=none")
    members = _members(tmp_path, "set")
    with pytest.raises(ConfigError, match="data.val_split=none gives no whole set"):
        gate_datamodule(_fusion(members, gate_data="val"), dm, members, tmp_path, {})


class _Pixels(nn.Module):
    """A member that can memorise: a linear classifier on the raw pixels (its "pool5")."""

    def __init__(self, in_channels: int = 1, num_classes: int = 6, **kw):
        super().__init__()
        self.fc2 = nn.Linear(in_channels * 32 * 384, num_classes)

    def forward_features(self, x):
        return x

    def classify(self, f):
        return self.fc2(torch.flatten(f, 1))

    def forward(self, x):
        return self.classify(x)


def _no_augmentation():
    return SimpleNamespace(augment_batch=lambda x, channels: x)


@pytest.mark.e2e  # a real entry point end to end, or trains
def test_gate_data_oof_no_member_scores_a_scan_it_trained_on(tmp_path):
    # random labels on noise: a member scores its own training scans right (memorised), any
    # other scan at chance, so out-of-fold accuracy tells whether a scan leaked
    register_model("pixels")(_Pixels)
    try:
        g = torch.Generator().manual_seed(0)
        n = 72
        x = torch.rand(n, 2, 32, 384, generator=g)
        y = torch.randint(0, 6, (n,), generator=g)
        sets = np.repeat(np.arange(6), n // 6)
        recipe = {"model_name": "pixels", "model_kwargs": {}, "epochs": 25, "batch_size": 12,
                  "optim": {"lr": 0.05, "momentum": 0.9, "weight_decay": 0.0, "schedule": "constant"}}
        recipes = {"depth": recipe, "reflectance": recipe}
        p_d, p_r = cross_fit(recipes, _no_augmentation(),
                             x, y, sets, 3, [x], {"accelerator": "cpu", "devices": 1}, seed=0)
        for p in (p_d, p_r):
            assert p.shape == (n, 6)
            torch.testing.assert_close(p.sum(1), torch.ones(n))
            assert (p.argmax(1) == y).float().mean() < 0.45
        # the same recipe, each scan's copy in the other group: the copies' scores are of
        # scans their member trained on, and memorised (else the check above could not fail)
        twice, labels = torch.cat([x, x]), torch.cat([y, y])
        p_own, _ = cross_fit(recipes, _no_augmentation(), twice, labels,
                             np.concatenate([2 * sets, 2 * sets + 1]), 2, [twice],
                             {"accelerator": "cpu", "devices": 1}, seed=0)
        assert (p_own.argmax(1) == labels).float().mean() > 0.9
    finally:
        unregister_model("pixels")


def test_cross_fitting_groups_are_whole_sets_that_cover_the_training_sets():
    sets = np.array([1, 1, 2, 3, 3, 3, 5, 6, 8, 9])
    groups = set_groups(sets, 3)
    assert sorted(np.concatenate(groups).tolist()) == [1, 2, 3, 5, 6, 8, 9]
    assert all(not set(a) & set(b) for i, a in enumerate(groups) for b in groups[i + 1:])
    with pytest.raises(ConfigError, match="only 7 scanning sets"):
        set_groups(sets, 8)


@pytest.mark.parametrize("gate_input", ["pool5", "probs", "probs+typicality"])
@pytest.mark.parametrize("right", ["reflectance", "depth"])
def test_a_gate_shown_one_member_always_wrong_learns_to_trust_the_other(right, gate_input):
    torch.manual_seed(0)
    fusion = AdaptiveFusion(create("vgg", width=0.125), create("vgg_hcc_rwmp", width=0.125),
                            gate_input=gate_input)
    n = 256
    y = torch.randint(0, 6, (n,))
    good, bad = (torch.nn.functional.one_hot(c, 6) * 0.85 + 0.025 for c in (y, (y + 1) % 6))
    p = {"depth": good if right == "depth" else bad, "reflectance": good if right != "depth" else bad}

    def inputs(k):  # features that say nothing of which member is right
        return GateInputs(torch.rand(k, 64, 1, 12), torch.rand(k, 64, 1, 12), p["depth"][:k],
                          p["reflectance"][:k])

    gate_dm = GateDataModule(None, inputs(n), y, 32, {})
    trainer = L.Trainer(max_epochs=8, **QUIET)
    trainer.fit(PlaceClassifier(fusion, lr=1e-2, schedule="cosine", model_name="adaptive_fusion"),
                datamodule=gate_dm)
    fusion.eval()
    with torch.no_grad():
        fusion(inputs(64)._replace(depth=torch.rand(64, 64, 1, 12)))
    w = fusion.last_weights[:, 1 if right == "reflectance" else 0]
    assert w.mean() > 0.9, w.mean()


def test_gate_auroc_ranks_w_reflectance_on_the_scans_only_one_member_gets_right():
    y = torch.zeros(6, dtype=torch.long)
    hot = torch.eye(6)
    p_d = hot[[0, 0, 1, 1, 0, 1]]  # depth right on scans 0, 1, 4
    p_r = hot[[1, 1, 0, 0, 0, 1]]  # reflectance right on 2, 3, 4; both wrong on 5
    # exactly one right: 0, 1 (depth), 2, 3 (reflectance); 4 and 5 do not count
    w_r = torch.tensor([0.1, 0.6, 0.5, 0.9, 0.0, 1.0])
    assert gate_auroc(w_r, p_d, p_r, y) == pytest.approx(0.75)  # 3 of the 4 pairs ordered
    assert gate_auroc(w_r, p_d, p_d, y) is None  # no scan with only one right


def test_the_gate_prior_is_the_kl_divergence_of_its_weights_from_even_ones():
    fusion = AdaptiveFusion(create("vgg", width=0.125), create("vgg_hcc_rwmp", width=0.125),
                            gate_prior=2.0).train()
    p = torch.full((3, 6), 1 / 6)
    w = torch.tensor([[0.5, 0.5], [1.0, 0.0], [0.25, 0.75]])
    fusion.mix(w, p, p)
    kl = torch.tensor([0.0, np.log(2), 0.25 * np.log(0.5) + 0.75 * np.log(1.5)])
    torch.testing.assert_close(fusion.penalty(), 2.0 * kl.float().mean(), atol=1e-6, rtol=1e-5)
    fusion.eval()
    fusion.mix(w, p, p)
    assert fusion.penalty() == 0.0  # a penalty of training only
    with pytest.raises(ConfigError, match="model.gate_prior=-1"):
        AdaptiveFusion(create("vgg", width=0.125), create("vgg_hcc_rwmp", width=0.125), gate_prior=-1)


def test_gate_corrupt_changes_only_the_extra_views_and_only_what_it_names():
    from mpo_lightning.models.gate_data import check_gate_corrupt, views

    torch.manual_seed(0)
    x = torch.rand(8, 2, 32, 384) * 0.5 + 0.1  # every pixel a return, none past full range
    plain = views(x, 3, seed=4)
    gain = views(x, 3, seed=4, corrupt=check_gate_corrupt({"intensity_gain": [2.0, 3.0]}, 3))
    assert gain[0] is x  # the scan itself is never corrupted
    for p, g in zip(plain[1:], gain[1:]):
        torch.testing.assert_close(g[:, 0], p[:, 0], rtol=0, atol=0)  # depth untouched
        assert (g[:, 1] > p[:, 1]).all()  # reflectance brightened on every scan
    scale = views(x, 2, seed=4, corrupt=check_gate_corrupt({"depth_scale": [1.5, 1.6]}, 2))
    torch.testing.assert_close(scale[1][:, 1], plain[1][:, 1], rtol=0, atol=0)
    ratio = scale[1][:, 0] / plain[1][:, 0]
    assert ((ratio > 1.49) & (ratio < 1.61)).all()  # one scene scale a scan, nothing lost
    dropped = views(x, 2, seed=4, corrupt=check_gate_corrupt({"ray_drop": 0.5}, 2))[1]
    lost = (dropped == 0).all(1)  # a lost return is lost in both channels
    assert 0 < lost.float().mean() < 0.5 and ((dropped == 0).any(1) == lost).all()


def test_gate_corrupt_refuses_what_a_view_cannot_take_naming_the_key():
    from mpo_lightning.models.gate_data import check_gate_corrupt

    assert check_gate_corrupt(None, 1) == {}
    with pytest.raises(ConfigError, match=r"model.gate_corrupt: .* model.gate_views=1"):
        check_gate_corrupt({"ray_drop": 0.3}, 1)
    with pytest.raises(ConfigError, match=r"model.gate_corrupt.sector_mix"):
        check_gate_corrupt({"sector_mix": 0.5}, 3)
    with pytest.raises(ConfigError, match=r"model.gate_corrupt.ray_drop=1.5"):
        check_gate_corrupt({"ray_drop": 1.5}, 3)
    with pytest.raises(ConfigError, match=r"model.gate_corrupt.blur: no such option"):
        AdaptiveFusion(create("vgg", width=0.125), create("vgg_hcc_rwmp", width=0.125),
                       gate_views=2, gate_corrupt={"blur": 1})


def _members_and_gate_inputs(n: int):
    """Two untrained members and n scans' gate inputs: their pool5s and random probabilities."""
    torch.manual_seed(0)
    d, r = create("vgg", width=0.125).eval(), create("vgg_hcc_rwmp", width=0.125).eval()
    with torch.no_grad():
        fd, fr = (m.forward_features(torch.rand(n, 1, 32, 384)) for m in (d, r))
    p = torch.softmax(torch.randn(2, n, 6) * 3, -1)
    return d, r, fd, fr, p, GateInputs(fd, fr, p[0], p[1])


def test_the_gate_reads_what_gate_input_names_and_nothing_else():
    n = 16
    d, r, fd, fr, p, inputs = _members_and_gate_inputs(n)
    other_pool5 = inputs._replace(depth=fd.flip(0), reflectance=fr.flip(0))  # other scans' pool5
    other_probs = inputs._replace(p_depth=p[0].flip(0))

    def w(fusion, x):
        with torch.no_grad():
            fusion(x)
        return fusion.last_weights

    def moved(a, b):
        return (a - b).abs().max() > 1e-4

    pool5 = AdaptiveFusion(d, r).eval()
    assert moved(w(pool5, inputs), w(pool5, other_pool5))
    assert not moved(w(pool5, inputs), w(pool5, other_probs))  # the paper's gate: pool5 only
    probs = AdaptiveFusion(d, r, gate_input="probs").eval()
    assert probs.gate[0].in_features == 12  # two members' log-probabilities of six classes
    assert not moved(w(probs, inputs), w(probs, other_pool5))
    assert moved(w(probs, inputs), w(probs, other_probs))
    typical = AdaptiveFusion(d, r, gate_input="probs+typicality").eval()
    assert typical.gate[0].in_features == 14
    y = torch.arange(n) % 6
    typical.fit_typicality(inputs, y)
    # pool5 reaches this gate only through the two typicality scores, in training as out of it
    for mode in (False, True):
        typical.train(mode)
        typical.gate[2].p = 0.0  # dropout off, so that the two passes compare
        assert moved(w(typical, inputs), w(typical, other_pool5))
    typical.eval()
    s = typical.typicality_scores(fd, fr)
    torch.testing.assert_close(typical.gate_features(fd, fr, p[0], p[1])[:, 12:], s)


def test_bad_gate_inputs_are_refused_naming_the_key():
    d, r = create("vgg", width=0.125), create("vgg_hcc_rwmp", width=0.125)
    with pytest.raises(ConfigError, match=r"model.gate_input='fc1': choose pool5, probs, "):
        AdaptiveFusion(d, r, gate_input="fc1")
    with pytest.raises(ConfigError, match=r"model.gate_input=probs\+typicality .* "
                       r"model.gate_typicality=1.0 would add them twice"):
        AdaptiveFusion(d, r, gate_input="probs+typicality", gate_typicality=1.0)


def test_gate_shrink_takes_the_weights_towards_even_ones_out_of_training_and_keeps_their_order():
    d, r, fd, fr, p, inputs = _members_and_gate_inputs(32)
    plain = AdaptiveFusion(d, r)
    shrunk = AdaptiveFusion(d, r, gate_shrink=0.25)
    torch.nn.init.normal_(plain.gate[3].weight, std=5.0)  # weights far from even ones
    shrunk.gate.load_state_dict(plain.gate.state_dict())

    def weights(fusion, training):
        fusion.train(training)
        fusion.gate[2].p = 0.0  # dropout off, so that the two modes compare
        with torch.no_grad():
            logp = fusion(inputs)
        return fusion.last_weights, logp

    (w, _), (ws, logp) = weights(plain, False), weights(shrunk, False)
    torch.testing.assert_close(ws, 0.5 + 0.25 * (w - 0.5))
    assert (ws - 0.5).abs().max() <= 0.125 + 1e-6 and (w - 0.5).abs().max() > 0.125
    assert torch.equal(ws[:, 1].argsort(), w[:, 1].argsort())  # the gate's ranking (its AUROC) kept
    torch.testing.assert_close(logp.exp(), ws[:, :1] * p[0] + ws[:, 1:] * p[1])  # what it mixes
    # the gate learns its weights unshrunk: in training the two gates are one
    torch.testing.assert_close(weights(shrunk, True)[0], weights(plain, True)[0])
    for bad in (0, 1.5, -0.2):
        with pytest.raises(ConfigError, match=rf"model.gate_shrink={bad}: in \(0, 1\]"):
            AdaptiveFusion(d, r, gate_shrink=bad)
